"""pivot_executor: the simulated feeding workcell and the pivot-grasp executor."""
