# The cell's pivoting parallel-jaw gripper (Carlisle et al. 1994): the one description the
# planner, pivot-plan, the executor and the workcell sim read (SI units: m, N, kg).
# Frames: the jaws close along the wrist's y axis; each fingertip pad turns freely on a
# bearing about that same axis (the passive pivot), the grasp axis through the pads' centres.
name: scara_pivot_gripper
jaws:
  max_opening: 0.14          # [m] largest distance between the two pad faces (both strokes)
  opening_clearance: 0.012   # [m] the jaws open this far beyond each contact before closing
  min_squeeze: 5.0           # [N] below this the flat pads do not seat firmly on the faces
  max_squeeze: 15.0          # [N] the jaws' force limit
fingers:                     # behind each pad, outward from its face along the closing axis
  width: 0.012               # [m] across the closing direction
  thickness: 0.004           # [m] along the closing direction
  length: 0.06               # [m] vertical
  lowest: 0.015              # [m] the finger's lower end above the grasp axis
bearing:
  # Each pad about its bearing, with the bearing's rotor (pads a tenth as heavy let the light
  # motor cover tumble off its grasp in the carry).
  inertia: 1.0e-5            # [kg m^2]
  damping: 5.0e-4            # [N m s/rad] the dampers' setting unless a close sets it
  # The COG at least this far below the axis, so that gravity turns the part against the
  # bearing's friction (near lambda = 0 the part hardly swings: in PyBullet's cell the sample
  # parts' pivots land right more often at 4 mm than at 2 mm, the chamfered block 21 of 24
  # set-downs against 18, the motor cover 14 of 20 against 11).
  min_hang_distance: 0.004   # [m]
  # For a turn of more than 90 deg, gravity's lever at the start, lambda sin(turn), at least
  # this: near a half turn the part starts from its inverted balance.
  min_start_lever: 0.002     # [m]
pads:
  thickness: 0.004           # [m] along the closing direction
  mass: 0.005                # [kg] each
  # The pads' lowest point at least this above the table when the jaws close: the least
  # grasp axis height is half the pad's height plus this (a square pad turned 45 deg on its
  # bearing reaches only 0.21 of its side further down, less than this for every pad below).
  table_clearance: 0.003     # [m]
  # Least distance of a contact (the pad's centre) from its face's edges; 0: the flat pads
  # press across an edge as well as inside a face.
  contact_edge_margin: 0.0   # [m]
  # The fingertip pads the cell offers, one pair mounted per part type (a tool change).
  # The least axis height is size / 2 + table_clearance, and a part lying on the belt is
  # picked by a transfer only with the axis above its COG (+ the 1 mm neutral hang) and below
  # its top: a plate h thick needs size < 2 h - 6 mm, so 4 mm pads are what a 6 mm plate
  # (the thinnest the cell is meant for) takes to the output.
  set:
    4mm: {shape: square, size: 0.004}    # size: side of a square, diameter of a round pad [m]
    6mm: {shape: square, size: 0.006}
    9mm: {shape: square, size: 0.009}
    12mm: {shape: square, size: 0.012}
  mounted: 12mm              # the pads fitted when nothing picks others
