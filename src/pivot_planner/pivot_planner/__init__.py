"""pivot_planner: stable poses, pivot-grasp transition matrices and reorientation plans."""
