# A lockstep participant's acknowledgement to workcell_sim (its lockstep mode: the sim steps on
# only when every live participant has handled the last state it published).
#
# Sent by the executor and the pose sensor after each state they handle, and again as a
# heartbeat while they are still busy with one (the executor awaiting the planner): the sim
# takes a participant that has sent nothing for its lockstep_timeout as gone and does not wait
# for it.

std_msgs/Header header                   # stamp: sim time of the newest state handled
                                         #   (joint_states / part_states) [s]
string participant                       # the sender's fully qualified node name
builtin_interfaces/Time frame_published  # pose sensor: stamp of the newest detection frame it
                                         #   published (zero: none)
bool handles_frames                      # executor: the sim also waits until it has handled
                                         #   the newest frame published
builtin_interfaces/Time frame_handled    # executor: stamp of the last detection frame it
                                         #   handled (zero: none yet)
uint32 commands_sent                     # executor: arm, gripper and belt commands published
                                         #   and remove_part requests sent since it started;
                                         #   the sim waits until it has received as many
