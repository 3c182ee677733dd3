# Counts since the last reset of the feeding cell.

uint32 arrived               # parts that entered the pick zone
uint32 fed
uint32 recirculated
uint32 failed
uint32 grasps                # pivot grasps executed in all
float64 parts_per_minute     # fed parts per minute of sim time [1/min]
float64 real_time_factor     # sim time / wall time [1]
string[] recirculation_reasons    # distinct reasons ...
uint32[] recirculation_counts     # ... and how many parts each
