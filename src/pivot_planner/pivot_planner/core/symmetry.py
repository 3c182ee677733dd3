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
Rotational symmetry of a part, and the classes of stable poses and yaws it makes equal.

A proper rotation g about the COG c is a **symmetry** of the part when the mesh moved by
x -> c + g (x - c) lies on the mesh again: every moved surface point within
``symmetry_distance * size`` of the surface (size: the bounding-box diagonal; Tolerances).
Mirror symmetries are not rotations and never count: a part and its mirror image are different
physical poses. The symmetries form a finite group G (a polyhedron has no continuous symmetry).

API (all ROS-free; rotations are (3, 3) matrices in the part frame, about the COG):

- ``part_symmetry(part) -> SymmetryGroup``: the group: ``rotations`` (order, 3, 3), identity
  first; ``rotation`` (the same as a scipy Rotation); ``order``; ``name`` (Schoenflies: C1,
  Cn, Dn, T, O, I); ``axes`` (SymmetryAxis: unit axis, fold n, ``continuous``);
  ``yaw_fold(normal)`` and ``yaw_free(normal)``.
- ``pose_classes(group, poses) -> PoseClasses``: stable poses i, j are in one class when
  some g in G maps normal n_i onto n_j; each class has its yaw fold k: resting on the class's
  facet, the part looks the same after a turn of 2 pi / k about the vertical.
- ``match_pose(group, poses, rotation, target_pose, target_yaw, ...) -> PoseMatch``: is a
  measured orientation R (world <- part) the target (pose, yaw) up to symmetry? Orientations
  R and R g are the same physical placement (R g maps the part onto the set R maps it onto),
  so R matches the target T = rest_rotation(n_target, yaw) when R = T g for some g. The match
  takes the g nearest R and reports the facet R rests on (g^T n_target), the tilt and the
  smallest yaw error modulo the symmetry. The part frame's origin moves with g unless it is
  the COG: compare positions through the COG.

**How the group is found.** The second-moment tensor of the solid about the COG commutes with
every symmetry, so:
- three distinct eigenvalues: every symmetry axis is an eigenvector, and only a 2-fold one
  (g maps each eigenvector to plus or minus itself), so the candidates are the eigenvectors;
- two equal eigenvalues: the third eigenvector is the only axis that can be more than 2-fold;
  2-fold axes lie in the plane of the equal pair, where the candidates are the directions to
  the corners, to the midpoints of edges between corners and the face normals, projected into
  it;
- three equal (cube, tetrahedron, icosahedron, ...): any of those directions unprojected, of
  any fold. A part near a sphere has thousands: the 256 whose turns of 2 to 5 fold (those of
  T, O and I) carry the most of 16 check corners onto corners are kept, and of their (axis,
  fold) pairs the 64 that carry the most, tried in that order (an exactly symmetric mesh
  carries all of them; a group of an only nearly symmetric tessellation may be missed).
Eigenvalues are equal within ``20 * symmetry_distance`` of their sum (a symmetry that holds
within the tolerance moves them by a few tolerances). Candidate folds about an axis come from
the part's corners (vertices where three planar faces with independent normals meet: corners
are intrinsic, a symmetry carries them onto corners): in each of the 6 outermost shells of
corners (radius and height about the axis) the farthest corner must be carried onto corners of
its shell at angles 2 pi / n; the folds 2 to 12 are tried as well, for a pattern that is
symmetric only within the tolerance (bolt holes whose circles' sides it does not divide).
Each candidate rotation and its inverse pass the distance test (core/surface_distance.py):
the corners and 2000 seeded area-weighted samples are moved, and each must lie within the
tolerance of a triangle, decided exactly (no false symmetry is accepted, none is missed for
want of samples). An accepted rotation's axis is refitted (Kabsch) to the corners it carries
near corners, since the test accepts an axis as far off as the tolerance allows; it then joins
the generators and the group is closed by composition; every new element must carry 128
corners onto the surface, and a generator whose closure does not close (near-symmetries can
generate an infinite group) is dropped. Axes the
corners vouch for are tried first, the highest fold first; a candidate that the group carries
onto a tested axis is skipped (its result is the same), and the search stops when no
candidate can add to the group (O and I are maximal; with a unique axis tried first, one
2-fold axis across it completes D_n). Typical cost (CPU): 5-50 ms for the sample parts,
0.3-0.6 s for a flange of 3000 triangles with 12 bolt holes, 1 s for a 5000-triangle sphere.

**Axisymmetric (continuous) axes.** A mesh has no truly continuous axis: a tessellated
cylinder with n sides has an n-fold axis. An axis is ``continuous`` when its fold is at least
``Tolerances.axisymmetric_fold`` (default 16) and the rotations by pi / n and pi / (2 n), where
a regular n-gon departs most from its circle, also pass the distance test: within the tolerance
every rotation about it maps the part onto itself, and the yaw about it is free. At the default
tolerance (1e-3 of the diagonal) a cylinder of radius r tessellated with 64 sides (sagitta
r (1 - cos(pi / 64)) = 1.2e-3 r) is continuous, one with 32 sides (4.8e-3 r) is a discrete D32.
The group itself stays the finite group of the mesh.
"""

from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from .errors import InvalidArgumentError, UnknownPoseError
from .orientation import DOWN, rest_rotation, rotation_about
from .part_model import PartModel
from .stable_poses import StablePose
from .surface_distance import SurfaceDistanceTest
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['SymmetryAxis', 'SymmetryGroup', 'PoseClasses', 'PoseMatch', 'part_symmetry',
           'pose_classes', 'match_pose', 'wrap_yaw']

# Moved points of the full test besides the corners: seeded area-weighted random samples,
# the first few of them tested before the rest.
_QUERY_SAMPLES = 2000
_FIRST_SAMPLES = 200
# Corners moved by each element of the closed group; the first few of them are also moved
# first by every candidate, and fail most false ones.
_ELEMENT_CHECK_POINTS = 128
_FIRST_CORNERS = 16
# Corners that rank the 2-fold candidates.
_SCORE_CORNERS = 64
# With three equal eigenvalues (any direction may be an axis) at most this many (axis,
# fold) pairs are tested, best ranked first: a part near a sphere has thousands of
# directions, and the groups possible then (T, O, I, or one accidentally as round) are
# found among the first few.
_ROUND_TESTS = 64
# ... out of the candidate pairs of this many axes, those whose turns of 2 to 5 fold keep the
# most corners.
_ROUND_AXES = 256
# Folds tried about every axis besides those the corners suggest: a feature pattern (bolt
# holes) that is symmetric only within the tolerance, its circles tessellated with a number
# of sides it does not divide, leaves no exactly matching corners.
_SMALL_FOLDS = tuple(range(2, 13))
# Shells of corners (radius and height about a candidate axis) that suggest folds.
_SHELLS = 6
# Largest fold looked for (a finer tessellation is far beyond any feeder's yaw resolution).
_MAX_FOLD = 360
_SEED = 20260516


@dataclass(frozen=True)
class SymmetryAxis:
    """
    A rotation axis of the group through the COG.

    axis : (3,) float   unit direction, part frame, first non-zero component positive
    """

    axis: np.ndarray
    fold: int              # the rotations about it are the multiples of 2 pi / fold
    continuous: bool       # axisymmetric within the tolerance (module docstring)


@dataclass(frozen=True)
class SymmetryGroup:
    """
    The proper rotations about the COG that map the part onto itself.

    rotations : (order, 3, 3) float   part-frame matrices, identity first
    centre : (3,) float   the COG they turn about
    """

    rotations: np.ndarray
    axes: Tuple[SymmetryAxis, ...]     # highest fold first
    name: str                          # Schoenflies symbol: C1, C2, Cn, D2, Dn, T, O, I
    centre: np.ndarray
    distance_tolerance: float          # the distance test's bound, part units
    angle_tolerance: float             # [rad] normals and axes closer than this are equal

    @property
    def order(self) -> int:
        return len(self.rotations)

    @property
    def rotation(self) -> Rotation:
        """Return the group as one scipy Rotation holding ``order`` rotations."""
        return Rotation.from_matrix(self.rotations)

    def stabiliser(self, normal) -> np.ndarray:
        """Return the indices of the rotations that fix the direction ``normal`` (3,)."""
        n = _unit(normal, 'normal')
        return np.flatnonzero(self.rotations @ n @ n >= np.cos(self.angle_tolerance))

    def yaw_fold(self, normal) -> int:
        """
        Return the yaw fold k of the part resting on the facet with outward normal ``normal``.

        The part looks the same after a turn of 2 pi / k about the vertical (1: no yaw symmetry).
        """
        return len(self.stabiliser(normal))

    def yaw_free(self, normal) -> bool:
        """Whether a continuous axis lies along ``normal``: any yaw looks the same."""
        n = _unit(normal, 'normal')
        return any(axis.continuous and abs(axis.axis @ n) >= np.cos(self.angle_tolerance)
                   for axis in self.axes)


@dataclass(frozen=True)
class PoseClasses:
    """Stable poses grouped by symmetry, classes ordered by their least pose id."""

    classes: Tuple[Tuple[int, ...], ...]   # pose ids of each class, ascending
    class_of: Tuple[int, ...]              # class of each pose, in the order of the poses
    yaw_folds: Tuple[int, ...]             # per class: yaw period 2 pi / k about the vertical
    yaw_free: Tuple[bool, ...]             # per class: a continuous axis is vertical

    def class_of_pose(self, pose_id: int) -> int:
        """Class of the stable pose with id ``pose_id``."""
        for index, members in enumerate(self.classes):
            if pose_id in members:
                return index
        raise UnknownPoseError(f'no stable pose with id {pose_id!r}; the poses are '
                               f'{sorted(i for c in self.classes for i in c)}')

    def yaw_period(self, class_id: int) -> float:
        """[rad] the yaw symmetry period of a class, 2 pi / k."""
        return 2.0 * np.pi / self.yaw_folds[class_id]


@dataclass(frozen=True)
class PoseMatch:
    """
    A measured orientation against a target (pose, yaw), up to the part's symmetry.

    symmetry : (3, 3) float   g with the measured R closest to rest_rotation(target) g
    """

    equivalent: bool       # tilt and yaw error within their tolerances (yaw ignored if free)
    pose_id: int           # the stable pose of the target's class the part rests on
    tilt: float            # [rad] angle between the measured down direction and its normal
    yaw_error: float       # [rad] measured minus target yaw, the smallest over the symmetry
    yaw_free: bool         # a continuous axis is vertical: the yaw does not matter
    symmetry: np.ndarray


def part_symmetry(part: PartModel, tolerances: Tolerances = DEFAULT_TOLERANCES
                  ) -> SymmetryGroup:
    """Return the rotational symmetry group of ``part`` about its COG (module docstring)."""
    tolerance = float(tolerances.symmetry_distance)
    if not np.isfinite(tolerance) or tolerance <= 0.0:
        raise InvalidArgumentError(f'symmetry_distance must be a positive finite fraction of '
                                   f'the part size, got {tolerances.symmetry_distance!r}')
    surface = _Surface(part, tolerance * part.size)
    angle_tolerance = float(tolerances.symmetry_angle)
    # Two rotations are one when they move no point within half the diagonal of the COG apart
    # by more than the distance tolerance.
    merge = 4.0 * tolerance
    generators = []
    group = np.eye(3)[None]
    unique, proposed = _candidates(surface, _second_moments(part), 20.0 * tolerance,
                                   angle_tolerance)
    if unique is None and len(proposed) > _ROUND_AXES:
        proposed = _likely_axes(surface, proposed)
    suggested = _suggested_folds(surface, np.array([axis for axis, _ in proposed]))
    # Folds highest first: the given ones, else the suggested and the small ones; and the
    # highest suggested (0: none).
    candidates = [(axis, list(folds), 0) if folds is not None else
                  (axis, sorted(more | set(_SMALL_FOLDS), reverse=True), max(more, default=0))
                  for (axis, folds), more in zip(proposed, suggested)]
    if unique is None and len(candidates) > 3:
        candidates = _ranked_turns(surface, candidates)
    else:
        # Axes the corners vouch for first: the group is found early, and then every
        # candidate that a symmetry carries onto a tested axis is settled. Axes of any fold
        # (the unique axis first) by their highest suggested fold, then the 2-fold
        # candidates by the share of corners their half turn carries onto corners.
        shares = surface.shares(_turns(np.array([a for a, _, _ in candidates]),
                                       np.full(len(candidates), np.pi)))
        order = sorted(range(len(candidates)), key=lambda i: (
            (0, -candidates[i][2]) if candidates[i][1] != [2] else (1, -shares[i])))
        candidates = [candidates[i] for i in order]
    # A candidate that the group carries onto a tested axis with the same folds is settled:
    # the rotations about g a are g R(a, t) g^T, symmetries exactly when R(a, t) is one.
    tested = np.zeros((len(candidates), 3))
    tested_folds = []
    for axis, folds, _ in candidates:
        images = group @ axis
        seen = np.abs(images @ tested[:len(tested_folds)].T) >= np.cos(angle_tolerance)
        if any(seen[:, k].any() and tested_folds[k] == folds for k in range(len(tested_folds))):
            continue
        tested[len(tested_folds)] = axis
        tested_folds.append(folds)
        for fold in folds:
            rotation = rotation_about(axis, 2.0 * np.pi / fold)
            if _contains(group, rotation, merge):
                break
            if not (surface.maps_onto_itself(rotation) and surface.maps_onto_itself(rotation.T)):
                continue
            rotation = surface.refined(axis, 2.0 * np.pi / fold)
            closed = _closure(generators + [rotation], merge, surface.max_order)
            if closed is None or not surface.elements_map_corners(
                    [e for e in closed if not _contains(group, e, merge)]):
                continue
            generators.append(rotation)
            group = closed
            break
        if _complete(group, unique):
            break
    axes = _axes(group, angle_tolerance, surface, tolerances.axisymmetric_fold)
    rotations = np.array(group)
    rotations.setflags(write=False)
    centre = np.array(part.com)
    centre.setflags(write=False)
    return SymmetryGroup(rotations=rotations, axes=axes, name=_schoenflies(len(group), axes),
                         centre=centre, distance_tolerance=tolerance * part.size,
                         angle_tolerance=angle_tolerance)


def pose_classes(group: SymmetryGroup, poses: Sequence[StablePose]) -> PoseClasses:
    """Group the stable poses into classes: i ~ j when some g maps n_i onto n_j."""
    if len(poses) == 0:
        raise InvalidArgumentError('pose_classes needs at least one stable pose')
    normals = np.array([pose.normal for pose in poses], dtype=np.float64)
    parent = list(range(len(poses)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    cosine = np.cos(group.angle_tolerance)
    for g in group.rotations[1:]:
        images, targets = np.nonzero((normals @ g.T) @ normals.T >= cosine)
        for i, j in zip(images, targets):
            parent[root(i)] = root(j)
    roots = [root(i) for i in range(len(poses))]
    ids = [pose.id for pose in poses]
    classes, class_of, first = [], [0] * len(poses), {}
    for index in sorted(range(len(poses)), key=lambda i: ids[i]):
        if roots[index] not in first:
            first[roots[index]] = len(classes)
            classes.append([])
        classes[first[roots[index]]].append(ids[index])
        class_of[index] = first[roots[index]]
    representative = [normals[ids.index(members[0])] for members in classes]
    return PoseClasses(classes=tuple(tuple(c) for c in classes), class_of=tuple(class_of),
                       yaw_folds=tuple(group.yaw_fold(n) for n in representative),
                       yaw_free=tuple(group.yaw_free(n) for n in representative))


def match_pose(group: SymmetryGroup, poses: Sequence[StablePose], rotation, target_pose: int,
               target_yaw: float = 0.0, tilt_tolerance: float = np.radians(5.0),
               yaw_tolerance: float = np.radians(5.0)) -> PoseMatch:
    """
    Tell whether a measured orientation is a target stable pose and yaw, up to symmetry.

    Whether the measured orientation ``rotation`` ((3, 3) matrix or scipy Rotation, world <-
    part) is the stable pose ``target_pose`` at yaw ``target_yaw`` [rad] (as in
    orientation.rest_rotation) up to the part's symmetry, within ``tilt_tolerance`` and
    ``yaw_tolerance`` [rad].

    The yaw error is that of the error rotation R (T g)^T about the vertical (its swing-twist
    twist), minimised over the symmetry, so it lies within half the class's yaw period.
    """
    measured = rotation.as_matrix() if isinstance(rotation, Rotation) else \
        np.asarray(rotation, dtype=np.float64)
    if measured.shape != (3, 3) or not np.isfinite(measured).all() or \
            not np.allclose(measured @ measured.T, np.eye(3), atol=1e-6) or \
            np.linalg.det(measured) <= 0.0:
        raise InvalidArgumentError(f'rotation must be a proper 3x3 rotation matrix, got '
                                   f'{np.asarray(rotation).tolist()}')
    if not np.isfinite(target_yaw):
        raise InvalidArgumentError(f'target_yaw must be a finite angle [rad], got '
                                   f'{target_yaw!r}')
    for name, value in (('tilt_tolerance', tilt_tolerance), ('yaw_tolerance', yaw_tolerance)):
        if not np.isfinite(value) or value < 0.0:
            raise InvalidArgumentError(f'{name} must be a finite non-negative angle [rad], '
                                       f'got {value!r}')
    by_id = {pose.id: pose for pose in poses}
    if target_pose not in by_id:
        raise UnknownPoseError(f'no stable pose with id {target_pose!r}; the poses are '
                               f'{sorted(by_id)}')
    target = rest_rotation(by_id[target_pose].normal, target_yaw)
    # Error rotations E_g = R (T g)^T in the world, one per symmetry g.
    errors = measured @ np.transpose(target @ group.rotations, (0, 2, 1))
    traces = np.trace(errors, axis1=1, axis2=2)
    best = int(np.argmax(traces))                   # the least rotation angle
    quaternion = Rotation.from_matrix(errors[best]).as_quat()
    yaw = wrap_yaw(2.0 * np.arctan2(quaternion[2], quaternion[3]))
    facet = group.rotations[best].T @ by_id[target_pose].normal
    down = measured.T @ DOWN
    tilt = float(np.arctan2(np.linalg.norm(np.cross(down, facet)), down @ facet))
    normals = np.array([pose.normal for pose in poses])
    pose_id = poses[int(np.argmax(normals @ facet))].id
    free = group.yaw_free(facet)
    equivalent = tilt <= tilt_tolerance and (free or abs(yaw) <= yaw_tolerance)
    return PoseMatch(equivalent=bool(equivalent), pose_id=pose_id, tilt=tilt,
                     yaw_error=float(yaw), yaw_free=free,
                     symmetry=np.array(group.rotations[best]))


def wrap_yaw(angle: float) -> float:
    """Return an angle wrapped into (-pi, pi]."""
    wrapped = float(np.mod(angle + np.pi, 2.0 * np.pi) - np.pi)
    return np.pi if wrapped == -np.pi else wrapped


class _Surface:
    """The part's surface about its COG: the distance test, its corners, the moved points."""

    def __init__(self, part: PartModel, distance: float):
        self.distance = distance
        self.size = part.size
        points = part.relative_vertices
        triangles = points[part.triangles]                          # (k, 3, 3)
        self.test = SurfaceDistanceTest(triangles, distance)
        rng = np.random.default_rng(_SEED)
        # Corners: three planar faces with independent normals meet there.
        normals = part.face_normals[part.triangle_face]
        spread = np.zeros((len(points), 3, 3))
        np.add.at(spread, part.triangles.reshape(-1),
                  np.repeat(np.einsum('ki,kj->kij', normals, normals), 3, axis=0))
        corner = np.linalg.eigvalsh(spread)[:, 0] > 1e-10 * np.maximum(
            np.trace(spread, axis1=1, axis2=2), 1.0)
        self.corners = points[corner]
        self.corner_tree = cKDTree(self.corners)
        self.corner_spacing = self.corner_tree.query(self.corners, k=2)[0][:, -1] \
            if len(self.corners) > 1 else np.zeros(len(self.corners))
        areas = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                              triangles[:, 2] - triangles[:, 0]), axis=1)
        chosen = rng.choice(len(areas), size=_QUERY_SAMPLES, p=areas / areas.sum())
        weights = rng.dirichlet(np.ones(3), size=_QUERY_SAMPLES)
        self.query = np.einsum('mv,mvi->mi', weights, triangles[chosen])
        pick = rng.permutation(len(self.corners))[:_ELEMENT_CHECK_POINTS]
        self.element_points = self.corners[pick]
        self.edge_midpoints = _corner_edge_midpoints(part, corner)
        self.face_normals = np.asarray(part.face_normals)
        self.max_order = max(120, 4 * len(self.corners))

    def maps_onto_itself(self, rotation) -> bool:
        """
        Run the distance test of ``rotation``, cheapest rejections first.

        A few corners first, then all of them (they fail most candidates), then a few samples (a
        corner moved onto a flat face passes), then the rest.
        """
        return all(self.test.within(points @ rotation.T) for points in
                   (self.element_points[:_FIRST_CORNERS], self.corners,
                    self.query[:_FIRST_SAMPLES], self.query[_FIRST_SAMPLES:]) if len(points))

    def refined(self, axis, angle):
        """
        Return the rotation by ``angle`` about ``axis``, the axis refitted to the corners.

        The axis is refitted to the corners the rotation carries near corners (nearer than
        half their spacing, so the nearest is the one; Kabsch): the test accepts an axis as far
        off as the tolerance allows (about a round axis, where corners slide along the rim, a
        lot), and the group closed from such generators would be as far off. The angle stays
        2 pi / n. The plain rotation when the refitted one does not pass.
        """
        rotation = rotation_about(axis, angle)
        gap, match = self.corner_tree.query(self.corners @ rotation.T)
        paired = gap <= np.maximum(self.distance, 0.5 * self.corner_spacing[match])
        if paired.sum() < 3:
            return rotation
        u, _, vt = np.linalg.svd(self.corners[paired].T @ self.corners[match[paired]])
        fitted = vt.T @ np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))]) @ u.T
        rotvec = Rotation.from_matrix(fitted).as_rotvec()
        if np.linalg.norm(rotvec) < 1e-9:
            return rotation
        refit = rotation_about(_line(rotvec) * np.sign(_line(rotvec) @ axis), angle)
        if np.abs(refit - rotation).max() < 1e-12:
            return rotation
        return refit if self.maps_onto_itself(refit) else rotation

    def shares(self, rotations, corners: int = _SCORE_CORNERS) -> np.ndarray:
        """
        Return (r,) for ``rotations`` (r, 3, 3): the share of check corners each maps onto corners.

        The share of the first ``corners`` check corners that each carries to within the tolerance
        of a corner.
        """
        points = self.element_points[:corners]
        if len(rotations) == 0 or len(points) == 0:
            return np.zeros(len(rotations))
        moved = np.einsum('rij,pj->rpi', rotations, points)
        gap, _ = self.corner_tree.query(moved.reshape(-1, 3))
        return (gap.reshape(len(rotations), -1) <= self.distance).mean(axis=1)

    def elements_map_corners(self, rotations) -> bool:
        """Every rotation of ``rotations`` (g, 3, 3) moves the check corners onto the surface."""
        if len(rotations) == 0:
            return True
        moved = np.einsum('gij,pj->gpi', np.asarray(rotations), self.element_points)
        return self.test.within(moved.reshape(-1, 3))


def _corner_edge_midpoints(part, corner):
    edges = np.unique(np.sort(part.triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1),
                      axis=0)
    edges = edges[corner[edges].all(axis=1)]
    return part.relative_vertices[edges].mean(axis=1)


def _second_moments(part):
    """(3, 3) integral of x x^T over the solid, x from the COG (tetrahedra from the COG)."""
    corners = part.relative_vertices[part.triangles]
    volumes = np.einsum('ij,ij->i', corners[:, 0], np.cross(corners[:, 1], corners[:, 2])) / 6.0
    total = corners.sum(axis=1)
    moments = np.einsum('kvi,kvj->kij', corners, corners) + np.einsum('ki,kj->kij', total, total)
    return (volumes[:, None, None] * moments).sum(axis=0) / 20.0


def _line(direction):
    """
    Return the unit direction with its first clearly non-zero component positive.

    One direction per line.
    """
    direction = direction / np.linalg.norm(direction)
    lead = direction[np.flatnonzero(np.abs(direction) > 1e-6)[0]]
    return direction if lead > 0 else -direction


def _directions(vectors, minimum):
    norms = np.linalg.norm(vectors, axis=1)
    keep = norms > minimum
    return [_line(v) for v in vectors[keep]]


def _candidates(surface, moments, relative_gap, angle_tolerance):
    """
    Return the candidate axes with the folds their eigenvalue structure allows.

    See the module docstring: the unique axis of two equal eigenvalues (None otherwise), and a
    list of (axis, folds or None for any fold), that unique axis first.
    """
    values, vectors = np.linalg.eigh(moments)
    gap = relative_gap * values.sum()
    low, high = values[1] - values[0] <= gap, values[2] - values[1] <= gap
    # Directions from the COG: to corners, to edge midpoints (their lengths matter only to tell
    # a direction from none), and the face normals.
    pool = np.concatenate([surface.corners, surface.edge_midpoints,
                           surface.face_normals * surface.size])
    candidates = []
    unique = None
    if low and high:
        candidates += [(_line(v), None) for v in vectors.T]
        candidates += [(d, None) for d in _directions(pool, surface.distance)]
    elif low or high:
        unique = _line(vectors[:, 2] if low else vectors[:, 0])
        candidates.append((unique, None))
        in_plane = pool - np.outer(pool @ unique, unique)
        # The corners' directions first: about a round axis every in-plane axis may pass
        # within the tolerance, and those are the tessellation's own.
        candidates += [(d, (2,)) for d in _directions(in_plane, surface.distance)]
        candidates += [(_line(v), (2,)) for v in vectors.T if abs(v @ unique) < 0.5]
    else:
        candidates += [(_line(v), (2,)) for v in vectors.T]
    kept = np.zeros((len(candidates), 3))
    unique_axes = []
    for axis, folds in candidates:
        if not (np.abs(kept[:len(unique_axes)] @ axis) >= np.cos(angle_tolerance)).any():
            kept[len(unique_axes)] = axis
            unique_axes.append((axis, folds))
    return unique, unique_axes


def _suggested_folds(surface, axes):
    """
    Return, per unit axis of ``axes`` (c, 3), the folds n that carry a corner onto corners.

    The corners at its radius and height at angles 2 pi / n, from the farthest corner of each of
    the _SHELLS outermost shells of corners about the axis (a feature whose tessellation is not
    symmetric within the tolerance still has symmetric corners in another shell). Vectorised over
    the axes: a round part has thousands of candidates.
    """
    corners, distance = surface.corners, surface.distance
    suggested = [set() for _ in range(len(axes))]
    if len(corners) == 0:
        return suggested
    squared = np.einsum('pi,pi->p', corners, corners)
    for start in range(0, len(axes), 256):
        chunk = axes[start:start + 256]
        columns = np.arange(len(chunk))
        height = corners @ chunk.T                                          # (p, c)
        radius = np.sqrt(np.maximum(squared[:, None] - height ** 2, 0.0))
        open_ = radius > distance
        for _ in range(_SHELLS):
            live = open_.any(axis=0)
            if not live.any():
                break
            reference = np.argmax(np.where(open_, radius, -np.inf), axis=0)   # (c,)
            ref_radius, ref_height = radius[reference, columns], height[reference, columns]
            same = open_ & (np.abs(radius - ref_radius) <= distance) & \
                (np.abs(height - ref_height) <= distance) & live
            open_ &= ~same
            u = corners[reference] - ref_height[:, None] * chunk
            u /= np.maximum(np.linalg.norm(u, axis=1), 1e-300)[:, None]
            v = np.cross(chunk, u)
            angles = np.mod(np.arctan2(corners @ v.T, corners @ u.T), 2.0 * np.pi)
            same &= angles * ref_radius > distance
            rows, cols = np.nonzero(same)
            angle = angles[rows, cols]
            nearest = np.round(2.0 * np.pi / angle)
            exact = (np.abs(angle - 2.0 * np.pi / np.maximum(nearest, 1.0)) * ref_radius[cols]
                     <= distance) & (nearest >= 2) & (nearest <= _MAX_FOLD)
            for col, n in set(zip(cols[exact].tolist(), nearest[exact].astype(int).tolist())):
                suggested[start + col].add(n)
    return suggested


def _turns(axes, angles):
    """(c, 3, 3) rotations by ``angles`` (c,) about unit ``axes`` (c, 3) (Rodrigues)."""
    cross = np.zeros((len(axes), 3, 3))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    cross -= cross.transpose(0, 2, 1)
    sine, cosine = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + sine * cross + (1.0 - cosine) * (cross @ cross)


def _likely_axes(surface, proposed):
    """
    Return the _ROUND_AXES candidate lines whose best turn carries most corners onto corners.

    The best turn of 2 pi / n, n = 2 to 5 (the folds of T, O and I), carries the most check
    corners onto corners, in their order.
    """
    axes = np.array([axis for axis, _ in proposed])
    folds = np.arange(2, 6)
    shares = surface.shares(_turns(np.repeat(axes, len(folds), axis=0),
                                   np.tile(2.0 * np.pi / folds, len(axes))), _FIRST_CORNERS)
    best = shares.reshape(len(axes), len(folds)).max(axis=1)
    keep = np.sort(np.argsort(-best, kind='stable')[:_ROUND_AXES])
    return [proposed[i] for i in keep]


def _ranked_turns(surface, candidates):
    """
    Rank the candidate (axis, fold) pairs of a part with three equal eigenvalues.

    With three equal eigenvalues any direction may be an axis of any fold: the candidate (axis,
    fold) pairs ranked by the share of check corners the turn carries onto corners (then the
    higher fold), at most _ROUND_TESTS of them, each as (axis, [fold], 0).
    """
    pairs = [(axis, fold) for axis, folds, _ in candidates for fold in folds]
    axes = np.array([axis for axis, _ in pairs])
    folds = np.array([fold for _, fold in pairs])
    shares = surface.shares(_turns(axes, 2.0 * np.pi / folds), _FIRST_CORNERS)
    order = sorted(range(len(pairs)), key=lambda i: (-shares[i], -folds[i]))[:_ROUND_TESTS]
    return [(pairs[i][0], [int(pairs[i][1])], 0) for i in order]


def _complete(group, unique):
    """
    Tell whether no candidate can add to ``group``.

    It is O or I (no finite rotation group is larger), or the unique axis was tested first and
    a half turn reverses it (the group is D_n with n the unique axis's fold; another 2-fold axis
    would combine with this one into a turn about the unique axis that is not in C_n).
    """
    traces = np.trace(group, axis1=1, axis2=2)
    if len(group) in (24, 60) and (np.abs(traces) < 1e-6).sum() >= 8:
        return True
    return unique is not None and bool(((group @ unique) @ unique < -0.5).any())


def _contains(group, rotation, merge):
    return bool((np.abs(group - rotation).max(axis=(1, 2)) <= merge).any())


def _closure(generators, merge, max_order):
    """All products of ``generators`` (identity first), None beyond ``max_order`` elements."""
    elements = [np.eye(3)]
    frontier = [np.eye(3)]
    while frontier:
        fresh = []
        for element in frontier:
            for generator in generators:
                product = generator @ element
                if not _contains(np.array(elements), product, merge):
                    elements.append(product)
                    fresh.append(product)
                    if len(elements) > max_order:
                        return None
        frontier = fresh
    return np.array(elements)


def _axes(group, angle_tolerance, surface, axisymmetric_fold):
    """Return the group's axes: each non-identity rotation's axis, grouped by line."""
    lines, counts = [], []
    if len(group) > 1:
        rotvecs = Rotation.from_matrix(group[1:]).as_rotvec()
        for rotvec in rotvecs:
            axis = _line(rotvec)
            for index, line in enumerate(lines):
                if abs(axis @ line) >= np.cos(angle_tolerance):
                    counts[index] += 1
                    break
            else:
                lines.append(axis)
                counts.append(1)
    axes = []
    for axis, count in zip(lines, counts):
        fold = count + 1
        continuous = fold >= axisymmetric_fold and all(
            surface.maps_onto_itself(rotation_about(axis, np.pi / (scale * fold)))
            for scale in (1, 2))
        axis.setflags(write=False)
        axes.append(SymmetryAxis(axis=axis, fold=fold, continuous=bool(continuous)))
    axes.sort(key=lambda a: (-a.fold, *(-np.round(a.axis, 9)).tolist()))
    return tuple(axes)


def _schoenflies(order, axes):
    if order == 1:
        return 'C1'
    top = axes[0].fold
    if order == top:
        return f'C{top}'
    if order == 2 * top:
        return f'D{top}'
    return {(3, 12): 'T', (4, 24): 'O', (5, 60): 'I'}.get((top, order), f'G{order}')


def _unit(vector, name):
    vector = np.asarray(vector, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(vector)) if vector.shape == (3,) else 0.0
    if vector.shape != (3,) or not np.isfinite(vector).all() or norm < 1e-12:
        raise InvalidArgumentError(f'{name} must be a finite non-zero 3-vector, got '
                                   f'{np.asarray(vector).tolist()}')
    return vector / norm
