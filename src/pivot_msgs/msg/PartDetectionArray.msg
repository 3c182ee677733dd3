# All parts detected in one camera frame.

std_msgs/Header header       # stamp: image exposure time (sim time in simulation); frame_id: world
PartDetection[] detections
