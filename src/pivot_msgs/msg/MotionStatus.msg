# Completion or failure of a gripper command. (The arm is driven through a joint trajectory
# controller, trajectory_msgs/JointTrajectory; its completion is read from joint_states. ARM
# stays reserved, not sent.)

uint8 ARM = 0
uint8 GRIPPER = 1

std_msgs/Header header       # stamp: sim time
uint8 source                 # ARM or GRIPPER
uint32 command_id            # the command this reports on
bool done                    # the command finished (successfully or not)
Status status                # SUCCESS, UNREACHABLE_POSE, MOTION_FAILED, ...
uint32 grasped_instance_id   # gripper: part held between the pads after CLOSE, 0 if none
