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
A PyBullet table for pivot-grasp physics checks.

The part rests on a stable pose, is hinged at two planned contacts (point-to-point
constraints, pybullet.md model B), lifted, lowered and released. The part body
(pivot_workcell_sim.part_body) collides as its convex hull, or as its convex decomposition
when non-convex, with the mesh's exact mass, COM and principal inertia.
"""

import numpy as np
import pybullet as p

from pivot_workcell_sim.part_body import create_part_body, part_pose
from pivot_workcell_sim.part_body import set_part_pose
from pivot_planner.core.orientation import DOWN, rest_rotation

STEP = 1.0 / 240.0


def angle_deg(a, b):
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


class Table:
    """A DIRECT-mode world with a ground plane and one part."""

    def __init__(self, part, density, friction=0.6, angular_damping=0.6, linear_damping=0.2):
        self.part = part
        self.client = p.connect(p.DIRECT)
        p.setGravity(0, 0, -9.81, physicsClientId=self.client)
        p.setPhysicsEngineParameter(fixedTimeStep=STEP, deterministicOverlappingPairs=1,
                                    physicsClientId=self.client)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=self.client)
        self.plane = p.createMultiBody(0, plane, physicsClientId=self.client)
        p.changeDynamics(self.plane, -1, lateralFriction=friction, restitution=0.0,
                         physicsClientId=self.client)
        self.body = create_part_body(self.client, part, density, lateral_friction=friction)
        # Damping stands in for the bearing friction that stops a real hanging part swinging.
        p.changeDynamics(self.body.body_id, -1, angularDamping=angular_damping,
                         linearDamping=linear_damping, physicsClientId=self.client)
        self.constraints, self.anchors = [], []

    def close(self):
        p.disconnect(self.client)

    def step(self, count):
        for _ in range(count):
            p.stepSimulation(physicsClientId=self.client)

    def pose(self):
        return part_pose(self.body)

    def down_in_part(self):
        """Gravity direction in the part frame: (3,)."""
        return self.pose()[1].T @ DOWN

    def place(self, rotation, gap=1e-4):
        """Teleport the part at rest with rotation (world <- part), lowest point ``gap`` up."""
        relative = self.part.vertices - self.part.com
        lowest = (rotation @ relative.T)[2].min()
        position = np.array([0.0, 0.0, gap - lowest]) - rotation @ self.part.com
        set_part_pose(self.body, position, rotation)
        p.resetBaseVelocity(self.body.body_id, [0, 0, 0], [0, 0, 0],
                            physicsClientId=self.client)

    def rest_on(self, pose, settle=120):
        self.place(rest_rotation(pose.normal))
        self.step(settle)

    def hinge(self, contacts):
        """Pin the part at part-frame points ``contacts`` to where they are now."""
        position, rotation = self.pose()
        for contact in contacts:
            world = position + rotation @ contact
            in_body = self.body.principal_axes.T @ (contact - self.body.com)
            cid = p.createConstraint(self.body.body_id, -1, -1, -1, p.JOINT_POINT2POINT,
                                     [0, 0, 0], in_body.tolist(), world.tolist(),
                                     physicsClientId=self.client)
            self.constraints.append(cid)
            self.anchors.append(world)

    def move_hinge(self, rise, steps):
        """Raise (or lower, rise < 0) the hinge by ``rise`` metres over ``steps`` steps."""
        start = [a[2] for a in self.anchors]
        for k in range(steps):
            fraction = (k + 1) / steps
            for cid, anchor, z in zip(self.constraints, self.anchors, start):
                anchor[2] = z + fraction * rise
                p.changeConstraint(cid, jointChildPivot=anchor.tolist(), maxForce=1000.0,
                                   physicsClientId=self.client)
            self.step(1)

    def lowest_point(self):
        position, rotation = self.pose()
        return float((position[:, None] + rotation @ self.part.vertices.T)[2].min())

    def release(self):
        for cid in self.constraints:
            p.removeConstraint(cid, physicsClientId=self.client)
        self.constraints, self.anchors = [], []

    def settle(self, max_steps=1200, quiet_steps=30):
        """Step until the part has been still for ``quiet_steps`` steps."""
        quiet = 0
        for k in range(max_steps):
            self.step(1)
            linear, angular = p.getBaseVelocity(self.body.body_id, physicsClientId=self.client)
            if k > 60 and np.linalg.norm(angular) < 0.02 and np.linalg.norm(linear) < 0.002:
                quiet += 1
                if quiet >= quiet_steps:
                    return
            else:
                quiet = 0

    def save(self):
        return p.saveState(physicsClientId=self.client)

    def restore(self, state):
        p.restoreState(stateId=state, physicsClientId=self.client)
