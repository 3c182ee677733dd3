# Copyright 2026 pivot_feeder_ws maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Where the tool goes for one pivot grasp (paper Sec. I, steps 1-3, and the Appendix).

ROS-free geometry shared by the executor and the simulator tests: from the observed part
pose, the planned grasp (part frame) and the goal, the jaw yaw and the tool waypoints, and
from the part's mass the jaws' squeeze and the pad bearings' damping. The gripper's numbers
(pads, fingers, jaw opening, squeeze limits, bearings) come from its one description,
pivot_planner.core.gripper (the cell's when none is given).
Poses are world <- part (position (3,), rotation (3, 3)) in metres.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
from scipy.spatial import ConvexHull, QhullError
import trimesh

from pivot_planner.core.gripper import NEUTRAL_HANG, GripperModel, cell_gripper
from pivot_planner.core.orientation import pivot_rotation, rest_rotation, yaw_about_vertical

__all__ = ['PivotMotion', 'plan_pivot_motion', 'wrap_angle', 'fingers_meet',
           'squeeze_force', 'SQUEEZE_SAFETY', 'part_inertia', 'bearing_damping',
           'DAMPING_RATIO', 'CARRY_SPEED', 'SWING_SETTLE', 'SETTLED_SPEED',
           'SETTLED_SPEED_CAPTURING', 'SETTLED_FOR']

CLEARANCE = 0.015       # tool clearance above the swinging part and below the jaws [m]
DROP = 0.002            # height of the part's support facet above the table at release [m]
FINGER_MARGIN = 0.002   # clearance kept from neighbouring parts [m]

# The lift starts the pivot and the part swings on while it is carried (the lift height clears
# the whole sweep). Before the set-down the swing must have died down: the pads turning slower
# than the motion's settled_speed for SETTLED_FOR, or SWING_SETTLE at most. At the swing's
# frequency (periods of 0.3 to 0.55 s for the sample parts) 1 rad/s is a swing of about 3 deg.
# An ordinary pivot grasp sets the part down face first, and the goal pose's capture region
# leaves it 30 deg or more about the axis, so 1 rad/s is enough: over the cell's transitions
# of the three sample parts in PyBullet (the executor's sequence, 4 yaws each) as many landed
# right at 1 rad/s as at 0.25 (the wait 0.2 to 0.6 s shorter). A capturing grasp releases
# the part in a configuration only just inside the capture region (2 % of the part's size
# below the barrier): with the fixed bearing damper of before, 1 rad/s tipped 6 of the
# chamfered block's 12 capturing set-downs the wrong way against 2 at 0.25, so it waited for
# 0.25 rad/s. With the dampers set for each grasp (below) the swing dies down faster and
# steadier. Over 240 bare-cell plans of each sample part (the executor's sequence from
# random start poses and yaws, as bench/bench_set_downs.py replays them; right set-downs,
# mean time per grasp):
#   settle rule (capturing speed, time below it)   0.25 rad/s, 0.08 s   0.5 rad/s, 0.05 s
#   notched block                                  240, 2.09 s          239, 2.05 s (*)
#   chamfered block                                220, 2.21 s          221, 2.07 s
#   motor cover                                    235, 2.30 s          233, 2.16 s
# (* 0.05 s alone: the notched block has no capturing grasp.) At 1 rad/s before a capturing
# set-down the motor cover's pose 1 (released 2.4 mm inside its capture region) landed right
# 12 times of 24 against 23 at 0.25. With the fixed damper 0.05 s had lost the motor cover 11
# set-downs of 240 against 0.08 s.
#
# At the arm's full limits the carry ends in a stop hard enough to fling a swinging part out
# of the pads (seen in the cell at 2.6 m/s); at half of them it takes 0.15 s longer.
CARRY_SPEED = 0.5       # fraction of the arm's limits while carrying a hanging part
SWING_SETTLE = 1.5      # [s] longest wait for the swing to settle before the set-down
SETTLED_SPEED = 1.0     # [rad/s] the part turning in the pads slower than this ...
SETTLED_SPEED_CAPTURING = 0.5    # [rad/s] ... or this, before a capturing set-down ...
SETTLED_FOR = 0.05      # [s] ... for this long: the swing has settled


# The squeeze holds SQUEEZE_SAFETY times the part's weight by friction on the two pads
# (2 mu N >= SQUEEZE_SAFETY m g), at least the gripper's min_squeeze (5 N: below it the flat
# pads do not seat firmly on the faces) and at most its max_squeeze (15 N).
# More is not safer: in PyBullet a squeeze far above a light part's weight makes the stiff pad
# contacts jolt the part about in the jaws during the lift and the carry (the 8 g motor cover
# turned 8 to 20 deg against both pads at 15 N), and the swing goes wrong. Over 240 bare-cell
# plans per part (bench/bench_set_downs.py, seed 6; 120 where marked *) the right set-downs:
#   notched block (162 g, mu 0.5):   5 N 43/120*, 8 N 97/120*, 11 N 118/120*, 12.7 N 239,
#                                    15 N 239, 25 N 120/120*
#   chamfered block (29 g, mu 0.6):  3 N 95/120*, 4 N 112/120*, 5 N 223, 6.5 N 113/120*,
#                                    8 N 111/120*, 15 N 203
#   motor cover (8 g, mu 0.6):       3 N 104/120*, 5 N 214, 6.5 N 103/120*, 8 N 102/120*,
#                                    15 N 179, 25 N 33/120*
# The rule gives 12.7, 5 and 5 N.
SQUEEZE_SAFETY = 8.0
GRAVITY = 9.81          # [m/s^2]


def squeeze_force(mass: float, mu: float, gripper: Optional[GripperModel] = None) -> float:
    """
    Return the jaws' squeeze [N] for a part of ``mass`` [kg] with pad friction ``mu`` [1].

    The squeeze is within the squeeze limits of ``gripper`` (None: the cell's).
    """
    if not mass > 0.0 or not mu > 0.0:
        raise ValueError(f'squeeze_force needs a positive mass and friction, got mass {mass} '
                         f'kg and mu {mu}')
    gripper = gripper or cell_gripper()
    holding = SQUEEZE_SAFETY * mass * GRAVITY / (2.0 * mu)
    return float(min(max(holding, gripper.min_squeeze), gripper.max_squeeze))


# The pad bearings' dampers are set for each grasp (the gripper's eddy-current dampers take a
# coil current): the part hanging in the pads is a pendulum of inertia I about the axis (the
# part's, plus both pads') and gravity stiffness m g h, damped at DAMPING_RATIO times the
# critical 2 sqrt(I m g h), shared by the two bearings. One fixed damper cannot serve an 8 g
# and a 162 g part: the 5e-4 N m s/rad the cell had before is 5 times critical for the motor
# cover hanging 5 mm below its axis (it crept towards its hang for seconds and was set down
# on the way) and 0.6 times for the notched block. Over 120 bare-cell plans per part at the
# squeeze above, the right set-downs and the mean time per grasp:
#   damping ratio      0.7           1.0           1.5           2.0         fixed 5e-4
#   notched block      117, 2.13 s   119, 2.10 s   120, 2.08 s   120, 2.10 s  120, 2.16 s
#   chamfered block     98, 2.20 s   108, 2.18 s   113, 2.20 s   112, 2.28 s  112, 2.39 s
#   motor cover        120, 2.26 s   120, 2.28 s   119, 2.33 s   107, 2.33 s  105, 2.23 s
DAMPING_RATIO = 1.5


def part_inertia(part, density: float) -> np.ndarray:
    """
    Return the (3, 3) inertia tensor [kg m^2] of ``part`` about its COG, in the part frame.

    ``part`` is a PartModel in metres, of uniform ``density`` [kg/m^3].
    """
    mesh = trimesh.Trimesh(np.asarray(part.vertices), np.asarray(part.triangles), process=False)
    mesh.density = float(density)
    return np.asarray(mesh.moment_inertia, dtype=np.float64)


def bearing_damping(inertia: np.ndarray, mass: float, grasp,
                    gripper: Optional[GripperModel] = None) -> Optional[float]:
    """
    Return the viscous damping [N m s/rad] of each pad bearing for ``grasp``.

    The bearings are those of ``gripper`` (None: the cell's), ``grasp`` on a part of ``mass``
    [kg] and ``inertia`` (3, 3) about its COG (part frame); None for a neutral hang (the
    gripper's own damping).
    """
    hang = float(grasp.hang_distance)
    if hang < NEUTRAL_HANG:
        return None
    gripper = gripper or cell_gripper()
    axis = np.asarray(grasp.axis, dtype=np.float64)
    about_axis = float(axis @ inertia @ axis) + mass * hang ** 2 + 2.0 * gripper.pad_inertia
    return DAMPING_RATIO * math.sqrt(about_axis * mass * GRAVITY * hang)


def wrap_angle(angle: float) -> float:
    """Return the angle in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


@dataclass(frozen=True)
class PivotMotion:
    """Tool waypoints of one pivot grasp: jaw centre positions (3,) and jaw yaws [rad]."""

    jaw_yaw: float            # closing direction along the world grasp axis R a
    opening: float            # jaw opening before closing [m]
    grasp_point: np.ndarray   # the axis centre, where the jaws close
    lift_height: float        # tool height for the swing
    retreat_height: float     # tool height after the release: the open jaws clear the part
    # Tool height above the grasp: the swing's, and clear of the part's top, since the open
    # jaws come in sideways.
    approach_height: float
    wrist_turn: float         # alpha: turn about the vertical after the pivot (Appendix)
    place_point: np.ndarray   # the axis centre at release
    expected_rotation: np.ndarray   # part orientation after placing, world <- part
    settled_speed: float = SETTLED_SPEED   # [rad/s] pad rate below which the swing has settled
    # [N] jaw squeeze force (squeeze_force); None: the gripper's largest.
    squeeze: Optional[float] = None
    # [N m s/rad] each pad bearing; None: the gripper's own (bearing_damping).
    bearing_damping: Optional[float] = None

    @property
    def approach_point(self):
        return np.array([self.grasp_point[0], self.grasp_point[1], self.approach_height])

    @property
    def place_above(self):
        return np.array([self.place_point[0], self.place_point[1], self.lift_height])

    @property
    def retreat_point(self):
        return np.array([self.place_point[0], self.place_point[1], self.retreat_height])


def plan_pivot_motion(position, rotation, grasp, part, goal_pose, goal_yaw, place_xy,
                      tumble=None, squeeze=None, damping=None, gripper=None):
    """
    Plan the waypoints that pivot a part with ``grasp`` onto ``goal_pose``.

    Waypoints for ``grasp`` (a pivot_planner Grasp, part frame, metres) on a part observed at
    (position, rotation), ending on ``goal_pose`` (StablePose) with yaw ``goal_yaw`` (None: no
    wrist turn, as between the grasps of a plan; a callable: called with the yaw the part would
    land at without a turn, it gives the yaw, e.g. the nearest of a symmetric part's equivalent
    yaws) and the axis centre above ``place_xy``.

    The part hangs with gravity along grasp.configuration q. For a capturing grasp q lies in
    the goal pose's capture region and ``tumble`` is the planner's tumble rotation Q (3, 3):
    the part is set down touching the table and, released, tumbles onto the goal pose, in
    orientation (hanging orientation) @ Q. None: an ordinary pivot grasp, q = f.
    ``squeeze`` [N] is the jaws' squeeze force, squeeze_force of the part (None: the
    gripper's largest), and ``damping`` the pad bearings' damping, bearing_damping of the
    grasp; ``gripper`` the GripperModel (None: the cell's).
    """
    gripper = gripper or cell_gripper()
    position = np.asarray(position, dtype=np.float64)
    rotation = np.asarray(rotation, dtype=np.float64)
    contacts = [position + rotation @ c for c in (grasp.contact_positive, grasp.contact_negative)]
    centre = 0.5 * (contacts[0] + contacts[1])
    axis_world = rotation @ grasp.axis
    jaw_yaw = math.atan2(axis_world[1], axis_world[0])
    opening = float(np.linalg.norm(contacts[0] - contacts[1])) + 2 * gripper.opening_clearance
    # The swing sweeps the part around the axis: clear its farthest point from the table.
    foot = part.com - grasp.hang_distance * grasp.configuration
    offsets = part.vertices - foot
    radial = offsets - np.outer(offsets @ grasp.axis, grasp.axis)
    reach = float(np.linalg.norm(radial, axis=1).max())
    lift_height = centre[2] + max(0.0, reach + CLEARANCE - centre[2])
    lift_height = max(lift_height, centre[2] + CLEARANCE)
    top = float((position + part.vertices @ rotation.T)[:, 2].max())
    approach_height = max(lift_height, top + CLEARANCE)
    hanging = pivot_rotation(rotation, grasp.axis, grasp.configuration)
    at_rest = hanging if tumble is None else hanging @ np.asarray(tumble, dtype=np.float64)
    natural_yaw = yaw_about_vertical(at_rest, goal_pose.normal)
    if goal_yaw is None:
        goal_yaw = natural_yaw
    elif callable(goal_yaw):   # the yaw chosen given the one the part would land at
        goal_yaw = float(goal_yaw(natural_yaw))
    wrist_turn = wrap_angle(goal_yaw - natural_yaw)
    # Set down with the hanging part's lowest point DROP above the table: for an ordinary
    # pivot grasp its goal facet, for a capturing one the vertex or edge it tumbles over.
    below_com = -float(((part.vertices - part.com) @ hanging[2]).min())
    axis_height = below_com + grasp.hang_distance + DROP
    expected_rotation = rest_rotation(goal_pose.normal, goal_yaw)
    heights = part.vertices @ expected_rotation[2]
    placed_top = DROP + float(heights.max() - heights.min())
    retreat_height = max(axis_height + CLEARANCE, placed_top + CLEARANCE)
    return PivotMotion(jaw_yaw=jaw_yaw, opening=opening, grasp_point=centre,
                       lift_height=float(lift_height), retreat_height=float(retreat_height),
                       approach_height=float(approach_height), wrist_turn=wrist_turn,
                       place_point=np.array([place_xy[0], place_xy[1], axis_height]),
                       expected_rotation=expected_rotation,
                       settled_speed=SETTLED_SPEED if tumble is None else
                       SETTLED_SPEED_CAPTURING,
                       squeeze=float(gripper.max_squeeze if squeeze is None else squeeze),
                       bearing_damping=None if damping is None else float(damping))


def fingers_meet(points, grasp_point, jaw_yaw: float, opening: float,
                 gripper: Optional[GripperModel] = None) -> bool:
    """
    Tell whether the open jaws, lowered to a grasp, would come down on a neighbouring part.

    The jaws of ``gripper`` (None: the cell's), opened to ``opening`` [m] and lowered to
    ``grasp_point`` (3,) with the closing direction at ``jaw_yaw`` [rad]; the neighbouring part
    given as its vertices in the world (n, 3): they meet if the convex footprint of its vertices
    above a pad's (or a finger's) lower end meets that pad's (finger's) footprint grown by
    FINGER_MARGIN. The pads at rest: their faces' width and height about the axis, their
    thickness outward; the fingers behind them.
    """
    gripper = gripper or cell_gripper()
    pad, finger = gripper.mounted_pad, gripper.finger
    points = np.asarray(points, dtype=np.float64)
    centre = np.asarray(grasp_point, dtype=np.float64)
    closing = np.array([math.cos(jaw_yaw), math.sin(jaw_yaw)])
    across = np.array([-closing[1], closing[0]])
    for lowest, inner, outer, half_width in (
            (-pad.half_height, 0.0, gripper.pad_thickness, pad.half_height),
            (finger.lowest, gripper.pad_thickness, gripper.pad_thickness + finger.thickness,
             finger.width / 2)):
        footprint = points[points[:, 2] > centre[2] + lowest - FINGER_MARGIN, :2]
        if not len(footprint):
            continue
        half_width += FINGER_MARGIN
        near = opening / 2 + inner - FINGER_MARGIN
        far = opening / 2 + outer + FINGER_MARGIN
        for side in (1.0, -1.0):
            shape = centre[:2] + np.array([side * a * closing + b * half_width * across
                                           for a, b in ((near, -1), (far, -1), (far, 1),
                                                        (near, 1))])
            if _convex_overlap(footprint, shape):
                return True
    return False


def _convex_overlap(points, polygon) -> bool:
    """
    Tell whether the convex hulls of two point sets in the plane ((n, 2), (k, 2)) overlap.

    They do if no edge normal of either separates them (separating axis theorem).
    """
    for hull in (points, polygon):
        try:
            ordered = hull[ConvexHull(hull).vertices]
        except QhullError:   # fewer than three points or all in a line: the other's edges
            continue
        edges = np.roll(ordered, -1, axis=0) - ordered
        for normal in np.stack([edges[:, 1], -edges[:, 0]], axis=1):
            a, b = points @ normal, polygon @ normal
            if a.max() < b.min() or b.max() < a.min():
                return False
    return True
