"""The navigation stack and multi-robot simulator: compiled monitors inside the planners.

Modules: `scenario` (YAML schema and checks), `world` (map geometry, distance fields),
`labelling` (observations for the specs, other robots' predicted futures), `dynamics` (the one
discrete unicycle model of prediction and execution), the three layers `mission`, `routes` and
`dwa` (trajectory), `navigator` (the layers composed per robot), `monitors` (the interface to
compiled monitors), `simulate` (moves the world, calls the navigators, records), `audit` (an
independent geometric check of a run), `plot` (the figure).
"""

from rvspec.nav.model.scenario import ScenarioError, load_scenario

__all__ = ["ScenarioError", "load_scenario", "run_scenario"]


def run_scenario(*args, **kwargs):
    """See `rvspec.nav.sim.simulate.run_scenario`."""
    from rvspec.nav.sim.simulate import run_scenario as run

    return run(*args, **kwargs)
