# Motor cover of the differential in pybullet_data (real CAD mesh, 612 triangles), nylon.
mesh: motor_cover.stl
units: 0.001
mu: 0.6
density: 1150.0
min_margin: 0.5         # [mm] drop marginal facets of the tessellated round
default_target_pose: 0
default_target_yaw: 0.0
