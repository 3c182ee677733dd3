# A sequence of pivot grasps that takes a part from one stable pose to another.

string part_id
uint32 start_pose_id
uint32 goal_pose_id
float64 goal_yaw                   # requested final yaw about the world vertical [rad]
float64 mu                         # friction the plan was checked against [1]
float64 worst_required_mu          # the largest required_mu along the plan [1]
PlanStep[] steps                   # empty when the part already rests on the goal pose
