# One interval of hang distances lambda over which one pair of part faces gives accessible
# pivot grasps for a transition (paper Sec. V, step 5). Part frame P scaled to metres.

float64 lambda_min              # lower end of the interval [m]
float64 lambda_max              # upper end of the interval [m]
float64 required_mu             # friction needed by every grasp of this interval [1]
uint32 face_positive            # mesh face touched by the contact met from +infinity along the axis
uint32 face_negative            # mesh face touched by the contact met from -infinity along the axis
