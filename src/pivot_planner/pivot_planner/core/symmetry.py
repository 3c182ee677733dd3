"""Rotational symmetry of a part, and the classes of stable poses and yaws it makes equal.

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
- three equal (cube, tetrahedron, icosahedron, ...): any of those directions unprojected.
Eigenvalues are equal within ``20 * symmetry_distance`` of their sum (a symmetry that holds
within the tolerance moves them by a few tolerances). Candidate folds about an axis come from
the part's corners (vertices where three independent planar faces meet: corners are intrinsic,
a symmetry maps them onto corners): the corner farthest from the axis must be carried onto
corners at its own radius and height, at angles 2 pi / n; the folds 2 to 6 are tried as well
for meshes whose tessellation is not symmetric. Each candidate rotation (and its inverse) is
verified by the distance test: the corners, the triangle centroids and seeded area-weighted
samples are moved, and their distance to the surface is the exact point-to-triangle distance
to the triangles of their nearest dense surface samples (cKDTree), which can overestimate the
distance but never underestimates it, so a false symmetry is never accepted. An accepted
rotation is added to the generators and the group closed by composition; every new element is
checked on the corners (up to 128 of them), and a generator whose closure does not close
(near-symmetries can generate an infinite group) or fails is dropped. The highest passing fold
per axis is kept, and candidates already in the group are skipped, so a D64 needs two tests.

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
from typing import Optional, Sequence, Tuple

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from trimesh.triangles import closest_point

from .errors import InvalidArgumentError, UnknownPoseError
from .orientation import DOWN, rest_rotation, rotation_about
from .part_model import PartModel
from .stable_poses import StablePose
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['SymmetryAxis', 'SymmetryGroup', 'PoseClasses', 'PoseMatch', 'part_symmetry',
           'pose_classes', 'match_pose', 'wrap_yaw']

# About this many samples cover the surface (each triangle within the spacing) for the
# exact distance test.
_COVERING_SAMPLES = 20000
# Nearest samples whose triangles bound a moved point's distance before the exact test.
_NEIGHBOURS = 4
# Moved points of the full test besides the corners: seeded area-weighted random samples.
_QUERY_SAMPLES = 2000
# Corners moved by each element of the closed group; the first few of them are also moved
# first by every candidate, and fail most false ones.
_ELEMENT_CHECK_POINTS = 128
_FIRST_CORNERS = 16
_FIRST_SAMPLES = 200
# Nearest samples whose triangles are searched for the closest point.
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
    """A rotation axis of the group through the COG.

    axis : (3,) float   unit direction, part frame, first non-zero component positive
    """

    axis: np.ndarray
    fold: int              # the rotations about it are the multiples of 2 pi / fold
    continuous: bool       # axisymmetric within the tolerance (module docstring)


@dataclass(frozen=True)
class SymmetryGroup:
    """The proper rotations about the COG that map the part onto itself.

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
        """The group as one scipy Rotation holding ``order`` rotations."""
        return Rotation.from_matrix(self.rotations)

    def stabiliser(self, normal) -> np.ndarray:
        """Indices of the rotations that fix the direction ``normal`` (3,): turns about it."""
        n = _unit(normal, 'normal')
        return np.flatnonzero(self.rotations @ n @ n >= np.cos(self.angle_tolerance))

    def yaw_fold(self, normal) -> int:
        """k: resting on the facet with outward normal ``normal``, the part looks the same after
        a turn of 2 pi / k about the vertical (1: no yaw symmetry)."""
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
    """A measured orientation against a target (pose, yaw), up to the part's symmetry.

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
    """The rotational symmetry group of ``part`` about its COG (module docstring)."""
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
    candidates = [(axis, *_folds(surface, axis, folds)) for axis, folds in proposed]
    # Axes the corners vouch for first: the group is found early, and then every candidate
    # that a symmetry carries onto a tested axis is settled (the rotations about g a are
    # g R(a, t) g^T, symmetries exactly when R(a, t) is one).
    candidates.sort(key=lambda item: -item[2])
    tested = np.zeros((len(candidates), 3))
    n_tested = 0
    for axis, folds, _ in candidates:
        images = group @ axis
        if (np.abs(images @ tested[:n_tested].T) >= np.cos(angle_tolerance)).any():
            continue
        tested[n_tested] = axis
        n_tested += 1
        for fold in folds:
            rotation = rotation_about(axis, 2.0 * np.pi / fold)
            if _contains(group, rotation, merge):
                break
            if not (surface.maps_onto_itself(rotation) and surface.maps_onto_itself(rotation.T)):
                continue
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
    """The stable poses grouped into classes: i ~ j when some g maps n_i onto n_j."""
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
    """Whether the measured orientation ``rotation`` (3, 3), world <- part, is the target
    stable pose ``target_pose`` at yaw ``target_yaw`` [rad] up to the part's symmetry.

    The yaw error is that of the error rotation R (T g)^T about the vertical (its swing-twist
    twist), minimised over the symmetry, so it lies within half the class's yaw period.
    """
    measured = np.asarray(rotation, dtype=np.float64)
    if measured.shape != (3, 3) or not np.isfinite(measured).all() or \
            not np.allclose(measured @ measured.T, np.eye(3), atol=1e-6) or \
            np.linalg.det(measured) <= 0.0:
        raise InvalidArgumentError(f'rotation must be a proper 3x3 rotation matrix, got '
                                   f'{np.asarray(rotation).tolist()}')
    for name, value in (('target_yaw', target_yaw), ('tilt_tolerance', tilt_tolerance),
                        ('yaw_tolerance', yaw_tolerance)):
        if not np.isfinite(value) or (name != 'target_yaw' and value < 0.0):
            raise InvalidArgumentError(f'{name} must be a finite{"" if name == "target_yaw" else " non-negative"} '
                                       f'angle [rad], got {value!r}')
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
    tilt = float(np.arccos(np.clip(down @ facet, -1.0, 1.0)))
    normals = np.array([pose.normal for pose in poses])
    pose_id = poses[int(np.argmax(normals @ facet))].id
    free = group.yaw_free(facet)
    return PoseMatch(equivalent=bool(tilt <= tilt_tolerance and (free or abs(yaw) <= yaw_tolerance)),
                     pose_id=pose_id, tilt=tilt, yaw_error=float(yaw), yaw_free=free,
                     symmetry=np.array(group.rotations[best]))


def wrap_yaw(angle: float) -> float:
    """An angle wrapped into (-pi, pi]."""
    wrapped = float(np.mod(angle + np.pi, 2.0 * np.pi) - np.pi)
    return np.pi if wrapped == -np.pi else wrapped


class _Surface:
    """The part's surface about its COG, ready for the distance test.

    Every triangle is covered by samples of its own, none of its points farther than
    ``spacing`` from one of them, so the triangles within the tolerance d of a point are
    among those of the samples within d + spacing: the test is exact.
    """

    def __init__(self, part: PartModel, distance: float):
        self.distance = distance
        self.size = part.size
        points = part.relative_vertices
        self.triangles = points[part.triangles]                     # (k, 3, 3)
        rng = np.random.default_rng(_SEED)
        # Corners: three planar faces with independent normals meet there.
        normals = part.face_normals[part.triangle_face]
        spread = np.zeros((len(points), 3, 3))
        np.add.at(spread, part.triangles.reshape(-1),
                  np.repeat(np.einsum('ki,kj->kij', normals, normals), 3, axis=0))
        corner = np.linalg.eigvalsh(spread)[:, 0] > 1e-10 * np.maximum(
            np.trace(spread, axis1=1, axis2=2), 1.0)
        self.corners = points[corner]
        areas = 0.5 * np.linalg.norm(np.cross(self.triangles[:, 1] - self.triangles[:, 0],
                                              self.triangles[:, 2] - self.triangles[:, 0]),
                                     axis=1)
        self.spacing = _covering_spacing(self.triangles, areas)
        samples, self.sample_triangle = _covering_samples(self.triangles, self.spacing)
        self.tree = cKDTree(samples)
        # Per triangle: its edges from the first corner, its unit normal and the inverse Gram
        # matrix of the edges (packed 00, 01, 11), for barycentric projections. A needle
        # triangle gets NaN: nothing projects into it (the exact test still measures it).
        self.edge1 = self.triangles[:, 1] - self.triangles[:, 0]
        self.edge2 = self.triangles[:, 2] - self.triangles[:, 0]
        self.normals = np.asarray(part.triangle_normals)
        d11 = np.einsum('ki,ki->k', self.edge1, self.edge1)
        d12 = np.einsum('ki,ki->k', self.edge1, self.edge2)
        d22 = np.einsum('ki,ki->k', self.edge2, self.edge2)
        determinant = d11 * d22 - d12 * d12
        with np.errstate(divide='ignore', invalid='ignore'):
            self.gram = np.column_stack([d22, -d12, d11]) / np.where(
                determinant > 1e-12 * np.maximum(d11, d22) ** 2, determinant, np.nan)[:, None]
        chosen = rng.choice(len(areas), size=_QUERY_SAMPLES, p=areas / areas.sum())
        weights = rng.dirichlet(np.ones(3), size=_QUERY_SAMPLES)
        self.query = np.einsum('mv,mvi->mi', weights, self.triangles[chosen])
        pick = rng.permutation(len(self.corners))[:_ELEMENT_CHECK_POINTS]
        self.element_points = self.corners[pick]
        self.edge_midpoints = _corner_edge_midpoints(part, corner)
        self.face_normals = np.asarray(part.face_normals)
        self.max_order = max(120, 4 * len(self.corners))

    def within(self, moved) -> bool:
        """Every point of ``moved`` (m, 3) lies within the tolerance of the surface. Most
        points are settled by an upper bound of their distance; the others are measured
        exactly, worst first, so that a false symmetry is refused after a few points."""
        gap = self._bounds(moved)
        suspects = np.flatnonzero(gap > self.distance)
        suspects = suspects[np.argsort(-gap[suspects])]
        start, batch = 0, 16
        while start < len(suspects):
            if not self._near(moved[suspects[start:start + batch]]).all():
                return False
            start, batch = start + batch, 8 * batch
        return True

    def _bounds(self, points):
        """(m,) upper bounds of the distances of ``points`` (m, 3) to the surface: the nearest
        sample's distance, or the distance to the plane of one of the nearest samples'
        triangles that the point projects into."""
        gap, nearest = self.tree.query(points, k=_NEIGHBOURS)
        bound = gap[:, 0].copy()
        rows = np.flatnonzero(bound > self.distance)
        if len(rows) == 0:
            return bound
        triangle = self.sample_triangle[nearest[rows]]                # (m, k)
        offset = points[rows, None, :] - self.triangles[triangle, 0]  # (m, k, 3)
        along1 = np.einsum('mki,mki->mk', offset, self.edge1[triangle])
        along2 = np.einsum('mki,mki->mk', offset, self.edge2[triangle])
        gram = self.gram[triangle]                                    # (m, k, 3): inverse
        u = gram[..., 0] * along1 + gram[..., 1] * along2
        v = gram[..., 1] * along1 + gram[..., 2] * along2
        inside = (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0)
        height = np.abs(np.einsum('mki,mki->mk', offset, self.normals[triangle]))
        bound[rows] = np.minimum(bound[rows], np.where(inside, height, np.inf).min(axis=1))
        return bound

    def _near(self, points) -> np.ndarray:
        """(m,) bool, exact: a triangle lies within the tolerance of each of ``points``."""
        found = self.tree.query_ball_point(points, self.distance + self.spacing)
        owner = np.repeat(np.arange(len(points)), [len(f) for f in found])
        if len(owner) == 0:
            return np.zeros(len(points), dtype=bool)
        triangle = self.sample_triangle[np.concatenate(found).astype(np.int64)]
        pairs = np.unique(owner * len(self.triangles) + triangle)
        owner, triangle = np.divmod(pairs, len(self.triangles))
        gap = np.linalg.norm(closest_point(self.triangles[triangle], points[owner])
                             - points[owner], axis=1)
        result = np.zeros(len(points), dtype=bool)
        result[owner[gap <= self.distance]] = True
        return result

    def maps_onto_itself(self, rotation) -> bool:
        """The distance test of ``rotation``: a few corners first, then all of them (they fail
        most candidates), then a few samples (a corner moved onto a flat face passes), then
        the rest."""
        return all(self.within(points @ rotation.T) for points in
                   (self.element_points[:_FIRST_CORNERS], self.corners,
                    self.query[:_FIRST_SAMPLES], self.query[_FIRST_SAMPLES:]) if len(points))

    def elements_map_corners(self, rotations) -> bool:
        """Every rotation of ``rotations`` (g, 3, 3) moves the check corners onto the surface."""
        if len(rotations) == 0:
            return True
        moved = np.einsum('gij,pj->gpi', np.asarray(rotations), self.element_points)
        return self.within(moved.reshape(-1, 3))


def _covering_spacing(triangles, areas):
    """A sample spacing giving about _COVERING_SAMPLES samples in all (fewer for slivers)."""
    spacing = np.sqrt(areas.sum() / _COVERING_SAMPLES)
    for _ in range(3):
        count = _covering_count(triangles, spacing)
        spacing *= np.sqrt(count / _COVERING_SAMPLES) if count > _COVERING_SAMPLES else 1.0
    return float(spacing)


def _rows(triangles, spacing):
    """Per triangle, its apex (the corner opposite the shortest edge), the two long edges
    from it, and the number of rows parallel to the short edge, ceil(longest / spacing)."""
    edges = np.stack([triangles[:, 2] - triangles[:, 1], triangles[:, 0] - triangles[:, 2],
                      triangles[:, 1] - triangles[:, 0]], axis=1)     # opposite each corner
    lengths = np.linalg.norm(edges, axis=2)
    apex = np.argmin(lengths, axis=1)
    index = np.arange(len(triangles))
    a = triangles[index, apex]
    b = triangles[index, (apex + 1) % 3]
    c = triangles[index, (apex + 2) % 3]
    rows = np.maximum(1, np.ceil(lengths.max(axis=1) / spacing)).astype(np.int64)
    return a, b - a, c - a, rows, lengths[index, apex]


def _covering_count(triangles, spacing):
    _, _, _, rows, short = _rows(triangles, spacing)
    return int((rows + 1 + (rows + 1) * np.ceil(short / spacing)).sum())


def _covering_samples(triangles, spacing):
    """Samples covering every triangle within ``spacing``, and the triangle of each.

    Row i of n (t = i / n) runs from a + t (b - a) to a + t (c - a) with ceil(t |bc| / s) + 1
    evenly spaced samples. A point a + t (b - a) + t u (c - b) is within |t - t_i| max(|ab|,
    |ac|) <= longest / (2 n) <= s / 2 of the point of its nearest row at the same u, which is
    within s / 2 of a sample of that row.
    """
    a, ab, ac, rows, short = _rows(triangles, spacing)
    owner = np.repeat(np.arange(len(triangles)), rows + 1)
    t = np.concatenate([np.arange(n + 1) / n for n in rows])
    across = np.ceil(t * short[owner] / spacing).astype(np.int64)
    row_owner = np.repeat(np.arange(len(owner)), across + 1)
    u = np.concatenate([np.arange(m + 1) / max(m, 1) for m in across])
    triangle = owner[row_owner]
    tt = t[row_owner][:, None]
    points = a[triangle] + tt * ab[triangle] + tt * u[:, None] * (ac[triangle] - ab[triangle])
    return points, triangle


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
    """Unit direction with its first clearly non-zero component positive (one per line)."""
    direction = direction / np.linalg.norm(direction)
    lead = direction[np.flatnonzero(np.abs(direction) > 1e-6)[0]]
    return direction if lead > 0 else -direction


def _directions(vectors, minimum):
    norms = np.linalg.norm(vectors, axis=1)
    keep = norms > minimum
    return [_line(v) for v in vectors[keep]]


def _candidates(surface, moments, relative_gap, angle_tolerance):
    """Candidate axes with the folds their eigenvalue structure allows (module docstring):
    the unique axis of two equal eigenvalues (None otherwise), and a list of (axis, folds or
    None for any fold), that unique axis first."""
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
        candidates += [(_line(v), (2,)) for v in vectors.T if abs(v @ unique) < 0.5]
        candidates += [(d, (2,)) for d in _directions(in_plane, surface.distance)]
    else:
        candidates += [(_line(v), (2,)) for v in vectors.T]
    kept = np.zeros((len(candidates), 3))
    unique_axes = []
    for axis, folds in candidates:
        if not (np.abs(kept[:len(unique_axes)] @ axis) >= np.cos(angle_tolerance)).any():
            kept[len(unique_axes)] = axis
            unique_axes.append((axis, folds))
    return unique, unique_axes


def _folds(surface, axis, folds):
    """Folds to try about ``axis``, highest first, and the highest the corners suggest (0:
    none). ``folds`` if given; else those that carry a corner onto corners at its radius and
    height at angles 2 pi / n, from the farthest corner of each of the _SHELLS outermost
    shells of corners (radius and height about the axis; a feature whose tessellation is
    not symmetric within the tolerance still has symmetric corners in another shell), and
    the small folds."""
    if folds is not None:
        return list(folds), 0
    height = surface.corners @ axis
    radial = surface.corners - np.outer(height, axis)
    radius = np.linalg.norm(radial, axis=1)
    suggested = set()
    unassigned = radius > surface.distance
    for _ in range(_SHELLS):
        if not unassigned.any():
            break
        reference = int(np.flatnonzero(unassigned)[np.argmax(radius[unassigned])])
        same = (np.abs(radius - radius[reference]) <= surface.distance) & \
            (np.abs(height - height[reference]) <= surface.distance)
        unassigned &= ~same
        u = radial[reference] / radius[reference]
        v = np.cross(axis, u)
        angles = np.mod(np.arctan2(radial[same] @ v, radial[same] @ u), 2.0 * np.pi)
        angles = angles[angles * radius[reference] > surface.distance]
        nearest = np.round(2.0 * np.pi / angles)
        exact = np.abs(angles - 2.0 * np.pi / np.maximum(nearest, 1.0)) * radius[reference] \
            <= surface.distance
        suggested |= {int(n) for n in nearest[exact] if 2 <= n <= _MAX_FOLD}
    return sorted(suggested | set(_SMALL_FOLDS), reverse=True), max(suggested, default=0)


def _complete(group, unique):
    """No candidate can add to ``group``: it is O or I (no finite rotation group is larger),
    or the unique axis was tested first and a half turn reverses it (the group is D_n with
    n the unique axis's fold; another 2-fold axis would combine with this one into a turn
    about the unique axis that is not in C_n)."""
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
    """The group's axes: each non-identity rotation's axis, grouped by line."""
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
