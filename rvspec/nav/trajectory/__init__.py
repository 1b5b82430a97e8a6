"""The trajectory layer: the dynamic window planner whose every candidate is filtered by the
trajectory monitors (`dwa`), and the observations the specs read on a rollout (`labelling`)."""
