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
Parts as PyBullet rigid bodies with the mesh's exact mass, COM and inertia.

PyBullet puts the body frame at the mesh origin and takes a bounding-box inertia unless told
otherwise (pybullet.md section 4), so the body here is built in the part's principal COM
frame with the mesh's exact mass and inertia. Its collision shape is the part's convex hull
when the part is convex, else a compound of the convex pieces of its decomposition
(convex_decomposition), so that jaws meet a non-convex part where the planner put the
contacts and not on a hull face spanning a notch. Poses are converted to the part frame P
(mesh axes and origin, metres) on the way in and out.
"""

from dataclasses import dataclass
import hashlib
import os
import tempfile

import numpy as np
import pybullet
import trimesh

from .convex_decomposition import DEFAULT_SETTINGS, decompose, write_hulls

__all__ = ['PartBody', 'inertial_properties', 'create_part_body', 'part_pose', 'set_part_pose',
           'part_velocity', 'hull_shape', 'hulls_shape', 'part_collision_shape']

_HULL_DIR = None


def hull_shape(client, vertices, flags=0):
    """
    Create a convex-hull collision shape of ``vertices`` (k, 3), loaded from an OBJ file.

    Only a file-based mesh gets the SAT contact features that give a resting face 3-4 contact
    points (a vertex list does not, and parts then chatter and spin on the belt).
    """
    return hulls_shape(client, [vertices], flags)


def hulls_shape(client, hulls, flags=0):
    """
    Create a collision shape of the convex hulls of each (k, 3) vertex array of ``hulls``.

    One OBJ object per hull, which PyBullet loads as one convex child each of a compound (every
    child with the SAT features of ``flags``).
    """
    global _HULL_DIR
    if _HULL_DIR is None:
        _HULL_DIR = tempfile.mkdtemp(prefix='pivot_hulls_')
    hulls = [np.ascontiguousarray(vertices, dtype=np.float64) for vertices in hulls]
    digest = hashlib.sha1()
    for vertices in hulls:
        digest.update(vertices.tobytes())
        digest.update(b'|')
    path = os.path.join(_HULL_DIR, f'{digest.hexdigest()[:20]}.obj')
    if not os.path.exists(path):
        if len(hulls) == 1:
            trimesh.convex.convex_hull(hulls[0]).export(path)
        else:
            write_hulls(path, hulls, 'body')
    return pybullet.createCollisionShape(pybullet.GEOM_MESH, fileName=path, flags=flags,
                                         physicsClientId=client)


def part_collision_shape(client, part, com, axes, flags=0, settings=DEFAULT_SETTINGS):
    """
    Create the part's collision shape in its principal COM frame.

    The frame has the columns of ``axes`` in the part frame and origin ``com``; the shape is the
    part's convex hull if convex, else its convex decomposition.
    """
    hulls = decompose(part.vertices, part.triangles, settings).hulls
    return hulls_shape(client, [(np.asarray(h) - com) @ axes for h in hulls], flags)


@dataclass(frozen=True)
class PartBody:
    """
    A part in a PyBullet world.

    principal_axes : (3, 3) float   columns: the principal axes in the part frame
    com : (3,) float                COG in the part frame [m]
    """

    body_id: int
    client: int
    mass: float
    com: np.ndarray
    principal_axes: np.ndarray


def inertial_properties(vertices, triangles, density):
    """
    Return mass [kg], COG (3,), principal moments (3,) [kg m^2] and axes (3, 3) of a mesh.

    The mesh is closed (metres) and of uniform density; the axes form a right-handed frame.
    """
    mesh = trimesh.Trimesh(vertices, triangles, process=False)
    mesh.density = float(density)
    moments, axes = np.linalg.eigh(mesh.moment_inertia)
    if np.linalg.det(axes) < 0.0:
        axes[:, 0] = -axes[:, 0]
    return float(mesh.mass), np.asarray(mesh.center_mass), moments, axes


def create_part_body(client, part, density, lateral_friction=0.5, collision_margin=1e-4,
                     position=(0.0, 0.0, 0.0), rotation=np.eye(3), flags=0,
                     decomposition=DEFAULT_SETTINGS):
    """
    Add the part (a pivot_planner PartModel in metres) to the world at the part-frame pose.

    The pose is (position, rotation world <- part). The first body of a non-convex mesh
    decomposes it (bounded by ``decomposition``'s budgets; cached in memory and on disk).
    """
    mass, com, moments, axes = inertial_properties(part.vertices, part.triangles, density)
    shape = part_collision_shape(client, part, com, axes, flags, decomposition)
    body = pybullet.createMultiBody(baseMass=mass, baseCollisionShapeIndex=shape,
                                    physicsClientId=client)
    pybullet.changeDynamics(body, -1, localInertiaDiagonal=moments.tolist(),
                            collisionMargin=collision_margin, lateralFriction=lateral_friction,
                            physicsClientId=client)
    handle = PartBody(body, client, mass, com, axes)
    set_part_pose(handle, position, rotation)
    return handle


def _matrix(quaternion):
    return np.array(pybullet.getMatrixFromQuaternion(quaternion)).reshape(3, 3)


def _quaternion(matrix):
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(matrix).as_quat()


def part_pose(handle):
    """(position (3,), rotation (3, 3)): the part frame P in the world."""
    position, orientation = pybullet.getBasePositionAndOrientation(
        handle.body_id, physicsClientId=handle.client)
    rotation = _matrix(orientation) @ handle.principal_axes.T
    return np.asarray(position) - rotation @ handle.com, rotation


def set_part_pose(handle, position, rotation):
    """Teleport the part so that its part frame P is at (position, rotation)."""
    rotation = np.asarray(rotation, dtype=np.float64)
    body_position = np.asarray(position, dtype=np.float64) + rotation @ handle.com
    pybullet.resetBasePositionAndOrientation(
        handle.body_id, body_position.tolist(), _quaternion(rotation @ handle.principal_axes),
        physicsClientId=handle.client)


def part_velocity(handle):
    """(linear (3,), angular (3,)) velocity of the part frame origin, world frame."""
    linear, angular = pybullet.getBaseVelocity(handle.body_id, physicsClientId=handle.client)
    position, rotation = part_pose(handle)
    com_world = position + rotation @ handle.com
    linear = np.asarray(linear) + np.cross(angular, position - com_world)
    return linear, np.asarray(angular)
