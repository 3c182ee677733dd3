# One part seen by the overhead vision system.

uint32 NOT_AT_REST = 4294967295

uint32 instance_id           # unique id of this physical part, stable while it stays in view
string part_type             # part_id in the parts library
geometry_msgs/Pose pose      # part frame P in the world frame W (z up) [m, quaternion]
uint32 stable_pose_id        # stable pose it rests on, or NOT_AT_REST while moving or leaning
float32 confidence           # detector confidence [0..1]
