"""The simulated feeding workcell: a PyBullet SCARA with a pivoting gripper over a conveyor
belt, and the workcell_sim node that serves it over ROS 2 topics and services.

The executor (pivot_executor) never imports this package; a real cell replaces it."""
