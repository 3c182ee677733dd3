# Convex chamfered block (7 faces), ABS plastic.
mesh: chamfered_block.stl
units: 0.001
mu: 0.6
density: 1050.0
default_target_pose: 0
default_target_yaw: 0.0
