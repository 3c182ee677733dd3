# The outcome of one part: every part that enters the cell ends with exactly one event.

uint8 FED = 0                # placed in the target pose at the output place
uint8 RECIRCULATED = 1       # sent back unfed; reason says why
uint8 FAILED = 2             # reported as lost or unaccounted for

std_msgs/Header header       # stamp: sim time of the outcome
uint32 instance_id
string part_type
uint8 outcome                # FED, RECIRCULATED or FAILED
Status reason                # why it was recirculated or failed (SUCCESS when fed)
uint32 target_pose_id
uint32 final_pose_id         # stable pose id observed at the end, PartDetection.NOT_AT_REST if unknown
uint32 grasps                # pivot grasps executed on this part
float64 duration             # sim time from detection to outcome [s]
