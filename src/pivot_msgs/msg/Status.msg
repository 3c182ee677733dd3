# Outcome of a service call, action or command: a machine-readable code and a human message.
# One shared vocabulary; each server has its own band (planner 1xx, workcell sim 2xx,
# executor and line supervisor 3xx), as navigation2 does.

uint16 SUCCESS = 0

# pivot_planner
uint16 UNKNOWN_PART = 101          # part_id is not in the parts library
uint16 INVALID_REQUEST = 102       # NaN, zero quaternion, negative mu, out-of-range id, ...
uint16 UNREACHABLE_GOAL = 103      # no plan within max_steps at this friction
uint16 PART_LOAD_FAILED = 104      # the part's mesh or definition failed validation
uint16 PATH_OUTSIDE_LIBRARY = 105  # a mesh path resolves outside parts_dir: refused, not read
uint16 NOT_AT_REST = 106           # observed orientation is not a stable pose (see message)
uint16 PLANNER_BUSY = 107          # still computing after request_timeout, or too many
                                   # computations under way: ask again later
uint16 PLANNER_INTERNAL_ERROR = 199

# workcell sim
uint16 UNREACHABLE_POSE = 201      # no inverse-kinematics solution within the joint limits
uint16 UNKNOWN_INSTANCE = 202      # no part instance with this id in the world
uint16 SPAWN_FAILED = 203
uint16 MOTION_FAILED = 204         # a joint did not reach its target within the time limit
uint16 SIM_INTERNAL_ERROR = 299

# executor and line supervisor
uint16 FEEDER_BUSY = 301
uint16 NO_DETECTION = 302          # the part was not seen by the sensor
uint16 GRASP_LOST = 303            # slip or drop detected while holding the part
uint16 WRONG_FINAL_POSE = 304      # the part did not end in the target stable pose
uint16 PLANNER_UNAVAILABLE = 305   # the plan service did not answer in time
uint16 CANCELLED = 306
uint16 JAWS_BLOCKED = 307          # another part lies where the open jaws would go
uint16 FEEDER_INTERNAL_ERROR = 399

uint16 code 0                      # one of the constants above; 0 = SUCCESS
string message                     # human-readable detail naming the problem and the value
