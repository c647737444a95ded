"""The solve: SolveOptions, the one kernel, the stop watch, lanes, simulate and Trajectory."""
