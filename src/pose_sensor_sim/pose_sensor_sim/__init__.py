"""pose_sensor_sim: a simulated overhead vision system."""
