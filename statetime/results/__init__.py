"""A solver's result: the sampled :class:`.trajectory.Trajectory`, the aerodynamic columns
added to it (:mod:`.postprocess`) and the a-posteriori checks that decide its status
(:mod:`.checks`)."""
