# Defaults of the workcell_sim node (ros2 run pivot_executor workcell_sim --ros-args
# --params-file config/workcell_sim.yaml). parts_dir defaults to the planner's library.
workcell_sim:
  ros__parameters:
    seed: 0                  # random drop orientations
    gui: false               # PyBullet GUI instead of headless
    state_rate: 50.0         # joint_states and part_states [Hz of sim time]
    clock_rate: 120.0        # /clock [Hz of sim time]
    real_time_factor: 0.0    # 0: as fast as the CPU allows
    belt_speed: 0.05         # initial belt speed [m/s]
    drop_height: 0.06        # spawned parts start this high above the belt [m]
    record_dir: ""           # PNG frames of the run go here ('' = none)
    record_period: 0.2       # sim time between frames [s]
    pads: ""                 # pads of the gripper's set for the run; '' = its mounted ones
