# Defaults of the pose_sensor node (ros2 run pose_sensor_sim pose_sensor --ros-args
# --params-file config/pose_sensor.yaml). parts_dir defaults to the planner's library.
pose_sensor:
  ros__parameters:
    rate: 10.0                      # frames per second of sim time [Hz]
    latency: 0.05                   # exposure to publication [s]
    fov_x_min: 0.2                  # field of view on the belt, world frame [m]
    fov_x_max: 0.6
    fov_y_min: -0.15
    fov_y_max: 0.15
    position_sigma: 0.0             # [m]
    yaw_sigma: 0.0                  # [rad]
    tilt_sigma: 0.0                 # [rad]
    miss_probability: 0.0           # per part and frame
    false_class_probability: 0.0    # per resting part and frame
    classification_tolerance: 0.087 # [rad]
    rest_linear_speed: 0.002        # [m/s]
    rest_angular_speed: 0.02        # [rad/s]
    seed: 0
    frame_id: world
