# Convex chamfered block (7 faces), ABS plastic.
mesh: chamfered_block.stl
units: 0.001
mu: 0.6
density: 1050.0
default_target_pose: 0
default_target_yaw: 0.0
# The planner's pick would be the 9 mm pads (pivot-grasp plans of 1.03 grasps expected against
# 1.32 with 12 mm pads, all poses fed), but the capturing set-downs from the chamfer poses 5 and
# 6 (11 % of drops) land right far less often on smaller pads: of 72 bare-cell starts
# (bench/bench_set_downs.py --seed 7) 66 right with 12 mm pads, 53 with 9 mm, 54 with 6 mm
# (poses 5 and 6: 18 of 24 against 5 and 6).
pads: 12mm
