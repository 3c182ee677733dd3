# Defaults of the pivot_planner node (ros2 run pivot_planner planner_node --ros-args
# --params-file config/planner.yaml). parts_dir defaults to share/pivot_planner/parts.
pivot_planner:
  ros__parameters:
    default_mu: 0.5                  # friction when neither request nor part gives one [1]
    max_jaw_opening: 0.0             # largest distance between the contacts [m]; 0: no limit
    fingertip_radius: 0.0            # least distance of a contact from its face edges [m]
    min_axis_height: 0.0             # least grasp axis height above the table [m]
    min_hang_distance: 0.004         # least distance of the COG below the grasp axis [m]
    min_start_lever: 0.002           # turns over 90 deg: least lambda sin(turn) at the start [m]
    min_well_depth: 0.001            # plans avoid passing poses in shallower wells [m]
    transient_depth: 0.02            # wells shallower than this x bounding radius: transient
    cache_size: 64                   # transition matrices kept
    classification_tolerance: 0.087  # resting when within this angle of a pose normal [rad]
    warm_up: true                    # prepare every library part at start-up
    marker_frame: world
