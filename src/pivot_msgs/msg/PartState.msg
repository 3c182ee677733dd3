# Ground-truth state of one part instance in the workcell simulator.

uint32 instance_id
string part_type
geometry_msgs/Pose pose       # part frame P (mesh frame in metres) in the world frame [m]
geometry_msgs/Twist twist     # velocity of the part frame origin, world frame [m/s, rad/s]
bool grasped                  # currently held by the gripper
