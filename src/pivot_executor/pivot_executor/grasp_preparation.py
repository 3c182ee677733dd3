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
Preparing a part's next grasp, ROS-free: its motion and actions, or why it cannot be made.

From the part's sighting and its plan step (or, with no step left, a transfer that keeps it
on the pose it rests on) to the actions of grasp_sequence, with the squeeze and bearing
damping of pivot_motion. Plans are kept per start pose (PlanCache): a plan depends only on
the stable pose a part rests on (its grasps are in the part frame; the motions come from the
observed pose), so one answer serves every part that arrives in the same pose.
"""

from collections import OrderedDict
from dataclasses import dataclass
import math
from typing import Optional, Tuple

from pivot_planner.core import NoTransferGraspError, transfer_grasp
from pivot_planner.core.gripper import transfer_grasp_limits

from .grasp_sequence import grasp_actions
from .pivot_motion import bearing_damping, fingers_meet, plan_pivot_motion, squeeze_force
from .target_pose import set_down_yaw

__all__ = ['PlanCache', 'PreparedGrasp', 'GraspRefused', 'GraspPreparation',
           'PLAN_CACHE_SIZE']

PLAN_CACHE_SIZE = 256   # plans kept (least recently used dropped)


class PlanCache:
    """Plans (tuples of PlannedStep) by key, each valid for a time; least recently used go."""

    def __init__(self, size=PLAN_CACHE_SIZE):
        self.size = size
        self._plans = OrderedDict()     # key -> (sim time stored, steps)

    def get(self, key, now, max_age) -> Optional[Tuple]:
        """Return the plan stored under ``key`` at most ``max_age`` [s] before ``now``."""
        cached = self._plans.get(key)
        if cached is None or now - cached[0] > max_age:
            return None
        self._plans.move_to_end(key)
        return cached[1]

    def put(self, key, now, steps):
        self._plans[key] = (now, tuple(steps))
        self._plans.move_to_end(key)
        while len(self._plans) > self.size:
            self._plans.popitem(last=False)


@dataclass(frozen=True, eq=False)
class PreparedGrasp:
    """The actions of the next grasp and what its set-down should leave the part on."""

    actions: tuple
    expected_pose: int
    final: bool                     # the plan's last set-down (at the output place)
    settled_speed: float            # [rad/s] the pads' rate below which the swing has settled


@dataclass(frozen=True)
class GraspRefused:
    """Why the next grasp cannot be made, with its pivot_msgs Status name."""

    reason: str
    code: str


class GraspPreparation:
    """The grasps of the cell's part types with its mounted gripper (transfers cached)."""

    def __init__(self, parts, gripper, symmetries, inertias):
        self.parts = parts
        self.gripper = gripper
        self.symmetries = symmetries
        self.inertias = inertias
        self._transfers = {}            # (part type, pose id, mu) -> Grasp, or why none (str)

    def transfer(self, part_type, pose_id, mu):
        """
        Return the transfer grasp that keeps a part of ``part_type`` in pose ``pose_id``.

        pivot_planner.core.transfer_grasp with the mounted pads' reach (the same limits as the
        planner's pivot grasps), or the reason there is none (str); computed once.
        """
        info = self.parts[part_type]
        key = (part_type, pose_id, mu)
        if key not in self._transfers:
            try:
                self._transfers[key] = transfer_grasp(info.model, info.poses[pose_id], mu,
                                                      transfer_grasp_limits(self.gripper))
            except NoTransferGraspError as error:
                self._transfers[key] = str(error)
        return self._transfers[key]

    def prepare(self, sighting, steps, step, resting_pose, target, settings, wrist_yaw,
                neighbours):
        """
        Return the PreparedGrasp of plan step ``step`` of ``steps`` for the part seen so.

        With no step left, a transfer on ``resting_pose`` (the pose of the target's class it
        rests on). ``target``: (pose id, yaw); ``settings``: CellSettings; ``wrist_yaw``: the
        jaws' yaw now [rad]; ``neighbours``: sightings of the other open parts on the table.
        GraspRefused if no transfer grasp reaches, or a neighbour lies where a finger of the
        open jaws would come down.
        """
        info = self.parts[sighting.part_type]
        target_pose, target_yaw = target
        if step >= len(steps):
            mu = settings.mu or info.definition.mu
            grasp = self.transfer(sighting.part_type, resting_pose, mu)
            if isinstance(grasp, str):
                return GraspRefused(f'in the target pose, but {grasp}', 'UNREACHABLE_GOAL')
            goal_pose, final, tumble = info.poses[resting_pose], True, None
        else:
            grasp, tumble = steps[step].grasp, steps[step].tumble
            goal_pose, final = info.poses[steps[step].pose_after], step == len(steps) - 1
        gripper = self.gripper
        place = (settings.place_x, settings.place_y) if final else \
            (settings.regrasp_x, settings.regrasp_y)
        # The last set-down turns to the target's equivalent on the goal pose (a pose of the
        # target's class) nearest the yaw it lands at: the least turn modulo the symmetry.
        group = self.symmetries[sighting.part_type]
        final_yaw = (lambda natural: set_down_yaw(group, info.poses, target_pose, target_yaw,
                                                  goal_pose.id, natural)) if final else None
        motion = plan_pivot_motion(sighting.position, sighting.rotation, grasp, info.model,
                                   goal_pose, final_yaw, place, tumble,
                                   squeeze_force(info.mass, info.definition.mu, gripper),
                                   bearing_damping(self.inertias[sighting.part_type],
                                                   info.mass, grasp, gripper), gripper)
        # Parallel jaws: psi and psi + pi grasp alike; take the one nearer the wrist's yaw.
        jaw_yaw = motion.jaw_yaw
        if abs(math.remainder(jaw_yaw - wrist_yaw, 2 * math.pi)) > math.pi / 2:
            jaw_yaw += math.pi
        opening = min(motion.opening, gripper.max_opening)
        for other in neighbours:
            neighbour = self.parts.get(other.part_type)
            if neighbour is not None and fingers_meet(
                    neighbour.model.vertices @ other.rotation.T + other.position,
                    motion.grasp_point, jaw_yaw, opening, gripper):
                return GraspRefused(f'part {other.instance_id} lies where the open jaws would '
                                    f'go', 'JAWS_BLOCKED')
        return PreparedGrasp(tuple(grasp_actions(motion, opening, jaw_yaw,
                                                 jaw_yaw + motion.wrist_turn,
                                                 settings.speed_scale)),
                             goal_pose.id, final, motion.settled_speed)
