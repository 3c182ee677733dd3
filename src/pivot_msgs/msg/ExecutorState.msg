# What the executor is doing now.

uint8 IDLE = 0
uint8 WAITING_FOR_PART = 1
uint8 PLANNING = 2
uint8 APPROACH = 3
uint8 GRASP = 4
uint8 PIVOT = 5
uint8 ROTATE = 6
uint8 PLACE = 7
uint8 RELEASE = 8
uint8 VERIFY = 9
uint8 FAULT = 10

std_msgs/Header header       # stamp: sim time
uint8 phase                  # one of the constants above
uint32 active_instance_id    # part being fed, 0 if none
uint32 current_step          # 0-based index of the plan step being executed
uint32 total_steps           # steps of the active plan
bool feeding                 # the line supervisor has started feeding
string message
