# Defaults of the pivot_planner core used by the CLI and the planner node.
pivot_planner:
  ros__parameters:
    default_mu: 0.5               # static friction when neither request nor part gives one [1]
    max_jaw_opening: 0.0          # [m]; 0 = no limit
    fingertip_radius: 0.0         # [m]; 0 = point fingers
    min_axis_height: 0.0          # [m]; 0 = no limit
