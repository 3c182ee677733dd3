# One ordered pair (from, to) of the transition matrix of pivot grasps.

uint32 from_pose_id
uint32 to_pose_id
bool accessible          # some accessible single pivot grasp exists (at any friction)
bool feasible            # accessible and required_mu <= the matrix's mu
float64 required_mu      # smallest friction for any accessible grasp [1]; meaningless if not accessible
PivotGrasp grasp         # optimal grasp (midpoint of the optimal interval); valid if accessible
LambdaInterval[] intervals   # the whole family of accessible grasps
