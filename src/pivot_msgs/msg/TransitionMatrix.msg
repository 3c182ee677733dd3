# The m x m matrix of single pivot grasps of a part (paper Sec. V, Fig. 8).

string part_id
float64 mu                       # static friction coefficient the matrix was checked against [1]
uint32 m                         # number of stable poses
StablePose[] stable_poses        # the m stable poses, in id order
TransitionEntry[] entries        # m*m entries, row-major: entries[i*m + j] is from i to j
uint32[] plan_lengths            # m*m fewest grasps from i to j at mu; 0 on the diagonal,
                                 # UNREACHABLE when no plan exists
uint32 UNREACHABLE = 4294967295
