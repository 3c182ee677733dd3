"""Where the tool goes for one pivot grasp (paper Sec. I, steps 1-3, and the Appendix).

ROS-free geometry shared by the executor and the simulator tests: from the observed part
pose, the planned grasp (part frame) and the goal, the jaw yaw and the tool waypoints.
Poses are world <- part (position (3,), rotation (3, 3)) in metres.
"""

from dataclasses import dataclass
import math

import numpy as np

from pivot_planner.core.orientation import pivot_rotation, rest_rotation, yaw_about_vertical

__all__ = ['PivotMotion', 'plan_pivot_motion', 'wrap_angle']

CLEARANCE = 0.015       # tool clearance above the swinging part and below the jaws [m]
JAW_CLEARANCE = 0.012   # jaw opening beyond the contact distance before closing [m]
DROP = 0.002            # height of the part's support facet above the table at release [m]


def wrap_angle(angle: float) -> float:
    """The angle in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


@dataclass(frozen=True)
class PivotMotion:
    """Tool waypoints of one pivot grasp: jaw centre positions (3,) and jaw yaws [rad]."""

    jaw_yaw: float            # closing direction along the world grasp axis R a
    opening: float            # jaw opening before closing [m]
    grasp_point: np.ndarray   # the axis centre, where the jaws close
    lift_height: float        # tool height for the swing
    wrist_turn: float         # alpha: turn about the vertical after the pivot (Appendix)
    place_point: np.ndarray   # the axis centre at release
    expected_rotation: np.ndarray   # part orientation after placing, world <- part

    @property
    def approach_point(self):
        return np.array([self.grasp_point[0], self.grasp_point[1], self.lift_height])

    @property
    def place_above(self):
        return np.array([self.place_point[0], self.place_point[1], self.lift_height])


def plan_pivot_motion(position, rotation, grasp, part, goal_pose, goal_yaw, place_xy):
    """Waypoints for ``grasp`` (a pivot_planner Grasp, part frame, metres) on a part observed
    at (position, rotation), ending on ``goal_pose`` (StablePose) with yaw ``goal_yaw`` and the
    axis centre above ``place_xy``."""
    position = np.asarray(position, dtype=np.float64)
    rotation = np.asarray(rotation, dtype=np.float64)
    contacts = [position + rotation @ c for c in (grasp.contact_positive, grasp.contact_negative)]
    centre = 0.5 * (contacts[0] + contacts[1])
    axis_world = rotation @ grasp.axis
    jaw_yaw = math.atan2(axis_world[1], axis_world[0])
    opening = float(np.linalg.norm(contacts[0] - contacts[1])) + 2 * JAW_CLEARANCE
    # The swing sweeps the part around the axis: clear its farthest point from the table.
    foot = part.com - grasp.hang_distance * grasp.configuration
    offsets = part.vertices - foot
    radial = offsets - np.outer(offsets @ grasp.axis, grasp.axis)
    reach = float(np.linalg.norm(radial, axis=1).max())
    lift_height = centre[2] + max(0.0, reach + CLEARANCE - centre[2])
    lift_height = max(lift_height, centre[2] + CLEARANCE)
    after_pivot = pivot_rotation(rotation, grasp.axis, goal_pose.normal)
    wrist_turn = wrap_angle(goal_yaw - yaw_about_vertical(after_pivot, goal_pose.normal))
    axis_height = goal_pose.com_height + grasp.hang_distance + DROP
    return PivotMotion(jaw_yaw=jaw_yaw, opening=opening, grasp_point=centre,
                       lift_height=float(lift_height), wrist_turn=wrist_turn,
                       place_point=np.array([place_xy[0], place_xy[1], axis_height]),
                       expected_rotation=rest_rotation(goal_pose.normal, goal_yaw))
