# A command to the pivoting parallel-jaw gripper.

uint8 OPEN = 0
uint8 CLOSE = 1

uint32 command_id            # echoed in MotionStatus
uint8 action 0               # OPEN or CLOSE
float64 opening 0.06         # OPEN: jaw opening between the pads [m]
float64 squeeze_force 20.0   # CLOSE: squeeze force, limited by the gripper [N]
float64 bearing_damping 0.0  # CLOSE: viscous damping of each pad bearing while this grasp is
                             # held [N m s/rad]; <= 0: the gripper's configured damping
