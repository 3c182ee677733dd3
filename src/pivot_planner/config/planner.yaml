# Defaults of the pivot_planner node (ros2 run pivot_planner planner_node --ros-args
# --params-file config/planner.yaml). parts_dir defaults to share/pivot_planner/parts.
pivot_planner:
  ros__parameters:
    default_mu: 0.5                  # friction when neither request nor part gives one [1]
    # gripper_file defaults to share/pivot_planner/config/gripper.yaml ('' = ideal fingers).
    pads: ""                         # mount these for every part; '' = per part type
    # Each limit, when > 0, overrides the gripper's (0: the gripper's):
    max_jaw_opening: 0.0             # largest distance between the contacts [m]
    fingertip_radius: 0.0            # least distance of a contact from its face edges [m]
    min_axis_height: 0.0             # least grasp axis height above the table [m]
    min_hang_distance: 0.0           # least distance of the COG below the grasp axis [m]
    min_start_lever: 0.0             # turns over 90 deg: least lambda sin(turn) at the start [m]
    min_well_depth: 0.001            # plans avoid passing poses in shallower wells [m]
    transient_depth: 0.02            # wells shallower than this x bounding radius: transient
    cache_size: 64                   # transition matrices kept
    classification_tolerance: 0.087  # resting when within this angle of a pose normal [rad]
    warm_up: true                    # prepare every library part at start-up
    marker_frame: world
