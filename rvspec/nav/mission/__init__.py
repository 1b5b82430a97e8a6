"""The mission layer: the mission monitor's goals become the robot's next location
(`layer`), chosen by a goal chooser (`goals`: nearest; `planner`: the mission automaton x
route costs search)."""
