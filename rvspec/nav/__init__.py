"""The navigation stack and multi-robot simulator: compiled monitors inside the planners.

Layers (one module each): `scenario` (YAML schema), `world` (map geometry), `labelling`
(observations for the specs), `dynamics` (unicycle), `dwa` (trajectory layer), `routes`
(route layer), `mission` (mission layer), `monitors` (the interface to compiled monitors),
`simulate` (the loop and its outputs), `plot` (the figure).
"""

from .scenario import ScenarioError, load_scenario

__all__ = ["ScenarioError", "load_scenario", "run_scenario"]


def run_scenario(*args, **kwargs):
    """See `rvspec.nav.simulate.run_scenario`."""
    from .simulate import run_scenario as run

    return run(*args, **kwargs)
