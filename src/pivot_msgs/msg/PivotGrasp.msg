# A pivot grasp: two contacts on a line L(t) = c + t a - lambda q through the part.
# Lifting the part on this line swings it about the line until the gravity direction in the
# part frame is q; for an ordinary pivot grasp q is the goal pose's normal f.
# All vectors and points in the part frame P (mesh axes and origin, scaled to metres).

uint32 start_pose_id                    # stable pose the part rests on before the grasp
uint32 goal_pose_id                     # stable pose it rests on after the grasp is set down
geometry_msgs/Point contact_positive    # contact met from +infinity along axis [m]
geometry_msgs/Point contact_negative    # contact met from -infinity along axis [m]
geometry_msgs/Vector3 axis              # unit axis direction a = (s x q) / |s x q| [1]
float64 hang_distance                   # lambda: COG distance below the axis after lifting [m]
float64 hang_distance_min               # lower end of this grasp's valid lambda interval [m]
float64 hang_distance_max               # upper end of this grasp's valid lambda interval [m]
float64 required_mu                     # smallest friction coefficient that holds this grasp [1]
bool capturing                          # true: pivots to q inside the capture region of the goal
geometry_msgs/Vector3 pivot_configuration  # q: gravity direction after pivoting, unit [1]
