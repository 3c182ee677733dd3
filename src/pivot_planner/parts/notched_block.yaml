# Non-convex extrusion like the paper's Fig. 3 (18 vertices, 11 faces), aluminium.
mesh: notched_block.stl
units: 0.001            # mesh in mm
mu: 0.5                 # aluminium on rubber pads
density: 2700.0         # [kg/m^3]
default_target_pose: 0
default_target_yaw: 0.0
