# One part type of the parts library.

string part_id                  # the part definition's file stem (e.g. "bracket")
string mesh_file                # mesh path relative to the parts library directory
float64 units                   # metres per mesh unit (0.001 for a mesh in mm) [m]
float64 mu                      # default static friction coefficient part/finger [1]
uint32 default_target_pose_id   # stable pose assembly needs, by default
float64 default_target_yaw      # final yaw about the world vertical, by default [rad]
bool loaded                     # the part validated and its stable poses are known
bool prepared                   # also its capture regions and capturing grasps: a first plan
                                # is answered without computing them (planner warm-up)
uint32 n_stable_poses
float64 mass                    # mass at the definition's density [kg]
Status status                   # why the part failed to load, when it did
