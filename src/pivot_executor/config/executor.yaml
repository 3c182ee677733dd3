# Defaults of the executor node (ros2 run pivot_executor executor --ros-args
# --params-file config/executor.yaml -p use_sim_time:=true).
executor:
  ros__parameters:
    feeding: false           # start feeding at once, else on feeder_control START
    pick_zone_x_min: 0.42    # pick zone on the belt, near the output [m]
    pick_zone_x_max: 0.58
    belt_half_width: 0.1     # the belt and pick zone span |y| up to this [m]
    belt_speed: 0.1          # while it brings the next part into the pick zone [m/s]
    place_x: 0.49            # output place of fed parts [m]
    place_y: -0.22
    regrasp_x: 0.59          # set-down spot between the grasps of a plan [m]
    regrasp_y: -0.22
    rest_timeout: 6.0        # longest wait to see a part at rest [s]
    camera_timeout: 1.0      # no detections this long [s]: the camera is down, the belt holds
    dependency_timeout: 5.0  # clock, joint_states or detections silent, or no planner, this long [s of wall time]: FAULT
    ledger_file: ''          # SQLite file of the ledger, survives a restart; '': memory only
    yaw_tolerance: 0.07      # largest final yaw error of a fed part [rad] (4 deg; a larger one is corrected by a transfer)
    mu: 0.0                  # planning friction; 0: the part definition's
    plan_cache_time: 120.0   # reuse a plan for parts in the same stable pose this long [s]; 0: never
    speed_scale: 1.0         # fraction of the arm limits for every motion (carrying: at most 0.5)
    max_attempts: 3          # failed grasps before recirculation
    max_yaw_corrections: 2   # transfers turning a part set down off the target yaw, not failures
    max_steps: 4             # most pivot grasps in a plan
    allow_capturing: true    # also capturing pivot grasps (tumble onto the goal after the set-down)
    pads: ""                 # pads of the gripper's set for the run; '' = its mounted ones
