# A motion goal for the SCARA arm: a cartesian tool pose, or joint targets.

uint8 CARTESIAN = 0
uint8 JOINTS = 1

uint32 command_id                    # echoed in MotionStatus
uint8 mode 0                         # CARTESIAN or JOINTS
geometry_msgs/Point tool_position    # jaw centre in the world frame [m] (CARTESIAN)
float64 wrist_yaw                    # jaw closing direction angle about the world vertical [rad],
                                     # reached exactly with the least wrist travel
bool elbow_left                      # elbow choice of the inverse kinematics (CARTESIAN)
float64[] joint_targets              # j1 [rad], j2 [rad], j3 [m], j4 [rad] (JOINTS)
float64 speed_scale 1.0              # fraction of the joint velocity and acceleration limits (0..1]
