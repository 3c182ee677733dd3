# Ground truth of every part instance in the simulated workcell, published at a fixed rate.

std_msgs/Header header        # stamp: sim time; frame_id: world
PartState[] parts
