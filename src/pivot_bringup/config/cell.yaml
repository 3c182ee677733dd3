# The feeding cell's one parameter file: every node of the cell reads it, from the wheel
# launcher (pivot_bringup.cell_launcher: --params-file) and from ros2 launch
# (launch/cell.launch.py) alike. The /**/ keys match the node in any namespace (/cell1, ...).
#
# Each node's section holds every parameter the node declares at the code's default, except
# the cell's deliberate overrides, which cell_description.CELL_OVERRIDES lists with the reason
# (test_cell_parameters fails when a default and this file drift apart). Not here: parts_dir
# and gripper_file (their defaults are install locations, share/pivot_planner/...: the node
# finds them itself; the launchers set parts_dir for a run on another library), pads (chosen
# per run for the part type by the launchers), slip_grasps (fault injection, unset) and
# lockstep_wait_for (unset: node names of a cell).

/**/pivot_planner:
  ros__parameters:
    use_sim_time: false
    default_mu: 0.5                  # friction when neither request nor part gives one [1]
    pads: ""                         # mount these for every part; '' = per part type
    # Each limit, when > 0, overrides the gripper's (0: the gripper's):
    max_jaw_opening: 0.0             # largest distance between the contacts [m]
    fingertip_radius: 0.0            # least distance of a contact from its face edges [m]
    min_axis_height: 0.0             # least grasp axis height above the table [m]
    min_hang_distance: 0.0           # least distance of the COG below the grasp axis [m]
    min_start_lever: 0.0             # turns over 90 deg: least lambda sin(turn) at the start [m]
    cache_size: 64                   # transition matrices kept
    request_timeout: 30.0            # a request waits this long for a result, then PLANNER_BUSY [s]
    max_computations: 8              # computations requests may start at once
    max_stable_poses: 500            # a part with more stable poses is refused
    classification_tolerance: 0.087  # resting when within this angle of a pose normal [rad]
    min_well_depth: 0.001            # plans avoid passing poses in shallower wells [m]
    transient_depth: 0.02            # wells shallower than this x bounding radius: transient
    warm_up: true                    # prepare every library part at start-up
    prepare_first: ""                # part types prepared first (comma-separated)
    # Cell override: computed results kept across restarts and shared by the cells of a
    # machine (pivot-plan precompute fills it); '' = none.
    result_store: "~/.cache/pivot_feeder/results.sqlite"
    marker_frame: world

/**/workcell_sim:
  ros__parameters:
    use_sim_time: false              # the sim is the clock: it publishes /clock
    autostart: true                  # configure + activate at start; false: wait for the supervisor
    pads: ""                         # pads of the gripper's set for the run; '' = its mounted ones
    seed: 0                          # random drop orientations
    gui: false                       # PyBullet GUI instead of headless
    record_dir: ""                   # PNG frames of the run go here ('' = none)
    world_journal: ""                # SQLite file of the parts in the world (a restart reports the lost ones); the wheel launcher sets one per cell
    state_rate: 50.0                 # joint_states and part_states [Hz of sim time]
    clock_rate: 120.0                # /clock [Hz of sim time]
    real_time_factor: 0.0            # 0: as fast as the CPU allows
    lockstep: false                  # true: after each state the world waits for the executor and the sensor (the integration tests)
    lockstep_timeout: 2.0            # lockstep: a participant silent this long [s of wall time] is not waited for
    belt_speed: 0.05                 # initial belt speed [m/s]
    belt_command_timeout: 2.0        # no belt_speed command this long [s]: the belt stops
    drop_height: 0.06                # spawned parts start this high above the belt [m]
    record_period: 0.2               # sim time between frames [s]
    slip_friction: 0.05              # pad friction of a slipping grasp (slip_grasps) [1]

/**/pose_sensor:
  ros__parameters:
    use_sim_time: true               # cell override: frames on the sim's clock
    autostart: true                  # configure + activate at start; false: wait for the supervisor
    # Cell override: the camera sees the belt's pick zone and the output table.
    fov_x_min: 0.2                   # field of view, world frame [m]
    fov_x_max: 1.0
    fov_y_min: -0.65
    fov_y_max: 0.12
    position_sigma: 0.0              # [m]
    yaw_sigma: 0.0                   # [rad]
    tilt_sigma: 0.0                  # [rad]
    miss_probability: 0.0            # per part and frame
    false_class_probability: 0.0     # per resting part and frame
    classification_tolerance: 0.087  # [rad]
    rest_linear_speed: 0.002         # [m/s]
    rest_angular_speed: 0.02         # [rad/s]
    rate: 10.0                       # frames per second of sim time [Hz]
    latency: 0.05                    # exposure to publication [s]
    seed: 0
    frame_id: world
    lockstep: false                  # with the sim's lockstep: frames on the states, each acknowledged

/**/executor:
  ros__parameters:
    use_sim_time: true               # cell override: motions and timeouts on the sim's clock
    autostart: true                  # configure + activate at start; false: wait for the supervisor
    pick_zone_x_min: 0.42            # pick zone on the belt, near the output [m]
    pick_zone_x_max: 0.58
    belt_half_width: 0.1             # the belt and pick zone span |y| up to this [m]
    belt_speed: 0.1                  # while it brings the next part into the pick zone [m/s]
    place_x: 0.49                    # output place of fed parts [m]
    place_y: -0.22
    regrasp_x: 0.59                  # set-down spot between the grasps of a plan [m]
    regrasp_y: -0.22
    rest_timeout: 6.0                # longest wait to see a part at rest [s]
    yaw_tolerance: 0.07              # largest final yaw error of a fed part [rad] (4 deg)
    tilt_tolerance: 0.087            # largest tilt of a fed part off its target pose's normal [rad] (5 deg)
    mu: 0.0                          # planning friction; 0: the part definition's
    plan_cache_time: 120.0           # reuse a plan for parts in the same stable pose this long [s]
    speed_scale: 1.0                 # fraction of the arm limits for every motion
    max_attempts: 3                  # failed grasps before recirculation
    max_yaw_corrections: 2           # transfers turning a part set down off the target yaw
    max_steps: 4                     # most pivot grasps in a plan
    allow_capturing: true            # also capturing pivot grasps
    camera_timeout: 1.0              # no detections this long [s]: the camera is down, the belt holds
    dependency_timeout: 5.0          # clock, joint_states or detections silent, or no planner, this long [s of wall time]: FAULT
    ledger_file: ""                  # SQLite file of the ledger, survives a restart; '': memory only
    feeding: false                   # start feeding at once, else on feeder_control START
    pads: ""                         # pads of the gripper's set for the run; '' = its mounted ones
    lockstep: false                  # with the sim's lockstep: each state acknowledged, the states tick the machine
