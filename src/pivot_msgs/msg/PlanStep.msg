# One pivot grasp of a reorientation plan.

uint32 index                                 # 0-based position in the plan
PivotGrasp grasp                             # the grasp, in the part frame
uint32 pose_before                           # stable pose id before this step
uint32 pose_after                            # stable pose id after this step
geometry_msgs/Quaternion orientation_after   # expected part orientation after the step, world <- part
                                             # (yaw of the part about the vertical set by the plan)
geometry_msgs/Quaternion tumble_rotation     # capturing step: the tumble after the set-down as a
                                             # rotation Q of the part frame (x, y, z, w): set down
                                             # touching in R (world <- part), the part comes to
                                             # rest in R Q (quasi-static). Identity otherwise.
