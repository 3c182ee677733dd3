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
Grasp plane, its section with the part, and the visible envelopes (paper Sec. IV-V).

For a start pose s and a final configuration q (the goal normal f for an ordinary pivot
grasp) the axis direction is a = (s x q)/|s x q| (Eq. 1) and the candidate axes are the lines
L_lambda(t) = c + t a - lambda q, lambda > 0 (Eq. 2): the grasp half-plane A. In plane
coordinates (lambda, t) every mesh triangle cut by A contributes one segment of the section
A n P (Fig. 4, 6). The contact met from +infinity along a is the section point of largest t at
that lambda (the upper envelope U), the one met from -infinity the smallest (L).

Exact, without sampling lambda: the segment end points split lambda into elementary
intervals; inside one, no end point lies and, the section being the boundary of a solid,
no two segments cross, so one segment is extreme over the whole interval and is found at
the interval's midpoint. Sorting the end points makes this O(n log n) per pair.
"""

from dataclasses import dataclass, field
from functools import cached_property
import math
from typing import Optional, Tuple

import numpy as np

from .envelope_sweep import section_segments, star_envelopes, sweep_envelopes
from .errors import InvalidArgumentError
from .pad_seating import OpenJaws
from .part_model import PartModel
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['GripperLimits', 'GraspInterval', 'GraspFamily', 'Grasp', 'axis_direction',
           'grasp_family']


@dataclass(frozen=True)
class GripperLimits:
    """
    Limits of a real gripper beyond the paper's ideal point fingers; None = no limit.

    Lengths in the part's units.
    """

    max_opening: Optional[float] = None      # largest distance between the two contacts
    # each contact at least this far from its face's edges
    fingertip_radius: Optional[float] = None
    # each contact at least this far from its face's concave edges, where the part stands in
    # front of the face (a T-profile's stem meeting its flange): a pad reaching that far from
    # its contact would bear on the other face instead (a convex edge a pad may overhang)
    pad_clearance: Optional[float] = None
    min_axis_height: Optional[float] = None  # axis height above the table in the start pose
    # lambda at least this: the COG hangs this far below the axis, so that gravity turns the
    # part against the bearing's friction (near lambda = 0 the hang is neutral).
    min_hang_distance: Optional[float] = None
    # For a turn of more than 90 deg, the COG's lever about the axis at the start,
    # lambda sin(angle(s, q)), at least this: near a half turn the part starts from its
    # inverted balance, where gravity can hardly start the swing against the bearing.
    min_start_lever: Optional[float] = None
    # Transfer grasps (core.transfer_grasps) only: the pads' half size (half the side of a
    # square pad, the radius of a round one) and thickness; a grasp is kept only where both
    # pads seat, no other part of the part in front of them (core.pad_seating). Pivot grasps
    # do not read them.
    pad_half_size: Optional[float] = None
    pad_depth: Optional[float] = None
    pad_square: bool = True
    # The open jaws as they come down beside a grasp (core.pad_seating.OpenJaws): a pivot or
    # transfer grasp is kept only where neither open pad nor finger lands on the part
    # (core.jaw_access). Capturing grasps do not read it yet: their lattice search would test
    # it at each of thousands of samples. None: point fingers, nothing comes down.
    open_jaws: Optional[OpenJaws] = None

    def __post_init__(self):
        for name in ('max_opening', 'fingertip_radius', 'pad_clearance', 'min_axis_height',
                     'min_hang_distance', 'min_start_lever', 'pad_half_size', 'pad_depth'):
            value = getattr(self, name)
            if value is not None and (not np.isfinite(value) or value < 0.0):
                raise InvalidArgumentError(f'gripper limit {name} must be a non-negative finite '
                                           f'number or None, got {value!r}')
        if self.open_jaws is not None:
            for name, value in vars(self.open_jaws).items():
                if not np.isfinite(value) or value < 0.0:
                    raise InvalidArgumentError(f'gripper limit open_jaws.{name} must be a '
                                               f'non-negative finite number, got {value!r}')


NO_LIMITS = GripperLimits()


@dataclass(frozen=True)
class GraspInterval:
    """A maximal lambda-interval over which the same two faces are the contacts."""

    lambda_min: float
    lambda_max: float
    face_positive: int     # planar face met from +infinity along a
    face_negative: int     # planar face met from -infinity along a
    required_mu: float     # tan of the larger of the two contact angles (inf: face parallel to a)


@dataclass(frozen=True)
class Grasp:
    """
    One pivot grasp: contacts on the line c + t a - lambda q.

    contact_positive, contact_negative, axis, configuration : (3,) float, part frame
    """

    contact_positive: np.ndarray
    contact_negative: np.ndarray
    axis: np.ndarray
    configuration: np.ndarray   # q: gravity direction in the part frame after pivoting
    hang_distance: float        # lambda
    interval: GraspInterval     # the optimal run's enclosing lambda range and faces
    required_mu: float


@dataclass(frozen=True)
class GraspFamily:
    """
    All accessible pivot grasps for one (s, q): the merged intervals and the envelopes.

    interval_bounds : (k, 2) float   merged lambda-intervals, ascending
    interval_faces : (k, 2) int      (face met from +inf, face met from -inf) per interval
    interval_mu : (k,) float         required friction per interval
    piece_bounds : (p, 2) float      elementary lambda-intervals of the envelopes
    upper_line, lower_line : (p, 2) float   t = t0 + slope * lambda on each piece
    """

    axis: np.ndarray
    configuration: np.ndarray
    interval_bounds: np.ndarray = field(repr=False)
    interval_faces: np.ndarray = field(repr=False)
    interval_mu: np.ndarray = field(repr=False)
    piece_bounds: np.ndarray = field(repr=False)
    upper_line: np.ndarray = field(repr=False)
    lower_line: np.ndarray = field(repr=False)
    com: np.ndarray = field(repr=False)

    @cached_property
    def intervals(self) -> Tuple[GraspInterval, ...]:
        """Return the merged intervals as objects (built on first use)."""
        return tuple(GraspInterval(float(b[0]), float(b[1]), int(f[0]), int(f[1]), float(mu))
                     for b, f, mu in zip(self.interval_bounds, self.interval_faces,
                                         self.interval_mu))

    @property
    def accessible(self) -> bool:
        return len(self.interval_mu) > 0

    @property
    def required_mu(self) -> float:
        """Smallest friction coefficient of any accessible grasp; inf when there is none."""
        return float(self.interval_mu.min()) if len(self.interval_mu) else float('inf')

    def contacts_at(self, hang_distance: float):
        """Contacts (positive, negative), each (3,), of the grasp at lambda = hang_distance."""
        bounds = self.piece_bounds
        if len(bounds) == 0 or not bounds[0, 0] <= hang_distance <= bounds[-1, 1]:
            raise InvalidArgumentError(f'lambda={hang_distance!r} has no accessible grasp')
        index = int(np.searchsorted(bounds[:, 1], hang_distance, side='left'))
        if hang_distance < bounds[index, 0]:
            # Inside a measure-zero gap between two pieces: the nearer piece's line holds.
            if bounds[index, 0] - hang_distance > hang_distance - bounds[index - 1, 1]:
                index -= 1
        t_upper = self.upper_line[index, 0] + self.upper_line[index, 1] * hang_distance
        t_lower = self.lower_line[index, 0] + self.lower_line[index, 1] * hang_distance
        foot = self.com - hang_distance * self.configuration
        return foot + t_upper * self.axis, foot + t_lower * self.axis

    def optimal_grasp(self, tolerances: Tolerances = DEFAULT_TOLERANCES) -> Optional[Grasp]:
        """
        Return the least-friction grasp; None if no grasp exists.

        At the midpoint of the longest contiguous run of least-friction intervals (largest
        positional tolerance).
        """
        if not self.accessible:
            return None
        best = self.required_mu
        good = self.interval_mu <= best + tolerances.friction_tie * max(1.0, best)
        bounds = self.interval_bounds
        # A run continues while the next interval is good and starts where this one ends.
        joined = np.zeros(len(good), bool)
        joined[1:] = good[1:] & good[:-1] & (bounds[1:, 0] <= bounds[:-1, 1])
        first = np.flatnonzero(good & ~joined)
        ends_here = np.zeros(len(good), bool)
        ends_here[:-1] = good[:-1] & ~joined[1:]
        ends_here[-1] = good[-1]
        last = np.flatnonzero(ends_here)
        longest = int(np.argmax(bounds[last, 1] - bounds[first, 0]))
        lo, hi = float(bounds[first[longest], 0]), float(bounds[last[longest], 1])
        middle = 0.5 * (lo + hi)
        chosen = first[longest] + int(np.searchsorted(bounds[first[longest]:last[longest] + 1, 1],
                                                      middle))
        chosen = min(chosen, last[longest])
        positive, negative = self.contacts_at(middle)
        mu = float(self.interval_mu[chosen])
        return Grasp(contact_positive=positive, contact_negative=negative, axis=self.axis,
                     configuration=self.configuration, hang_distance=middle,
                     interval=GraspInterval(lo, hi, int(self.interval_faces[chosen, 0]),
                                            int(self.interval_faces[chosen, 1]), mu),
                     required_mu=mu)


def axis_direction(start_normal, configuration, tolerances: Tolerances = DEFAULT_TOLERANCES):
    """
    Return the grasp axis a = (s x q)/|s x q| (Eq. 1).

    None when s and q are parallel or anti-parallel.
    """
    s, q = start_normal, configuration
    axis = np.array([s[1] * q[2] - s[2] * q[1], s[2] * q[0] - s[0] * q[2],
                     s[0] * q[1] - s[1] * q[0]], dtype=np.float64)
    norm = float(np.sqrt(axis @ axis))
    if norm <= tolerances.parallel_sine:
        return None
    return axis / norm


def grasp_family(part: PartModel, start_normal, configuration,
                 limits: GripperLimits = NO_LIMITS, start_com_height: Optional[float] = None,
                 method: str = 'auto', tolerances: Tolerances = DEFAULT_TOLERANCES,
                 axis=None) -> Optional[GraspFamily]:
    """
    Every accessible pivot grasp from pose ``start_normal`` pivoting to ``configuration``.

    start_normal, configuration : (3,) float unit vectors (s and q)
    ``start_com_height`` is needed only for ``limits.min_axis_height``.
    ``method``: 'sweep' is the general O(n log n) path; 'star' the O(n) boundary walk for parts
    star-shaped about the COG (falling back to 'sweep' on a degenerate plane); 'auto' takes
    'star' whenever the part is star-shaped.
    ``axis`` (3,): the axis direction, a unit vector orthogonal to s and q; needed when q = s
    (a transfer grasp, which keeps the pose: any horizontal axis will do), else Eq. 1's.
    Returns None when s and q are parallel or anti-parallel (no single pivot axis) and no
    ``axis`` is given.
    """
    if method not in ENVELOPE_METHODS:
        raise InvalidArgumentError(f'envelope method must be one of {ENVELOPE_METHODS}, '
                                   f'got {method!r}')
    s = np.asarray(start_normal, dtype=np.float64)
    q = np.asarray(configuration, dtype=np.float64)
    if axis is None:
        axis = axis_direction(s, q, tolerances)
        if axis is None:
            return None
    else:
        axis = _checked_axis(axis, s, q)
    com = part.com
    lambda_low, lambda_high = 0.0, np.inf
    if limits.min_hang_distance is not None:
        lambda_low = float(limits.min_hang_distance)
    if limits.min_start_lever is not None and limits.min_start_lever > 0.0 and q @ s < 0.0:
        # |s x q| is the sine of the turn (not 0: axis_direction found an axis), by
        # components: np.cross costs more than the rest of this (the capture search builds
        # thousands of families), and 1 - cos^2 loses a near half turn's sine to rounding.
        sx, sy, sz = (float(x) for x in s)
        qx, qy, qz = (float(x) for x in q)
        sine = math.sqrt((sy * qz - sz * qy) ** 2 + (sz * qx - sx * qz) ** 2 +
                         (sx * qy - sy * qx) ** 2)
        lambda_low = max(lambda_low, float(limits.min_start_lever) / sine)
    if limits.min_axis_height is not None:
        if start_com_height is None:
            raise InvalidArgumentError('min_axis_height needs the start pose COG height')
        # Axis height in the start pose: com_height + lambda (q . s), linear in lambda.
        rate = float(q @ s)
        need = limits.min_axis_height - start_com_height
        if abs(rate) < tolerances.parallel_sine:
            if need > 0.0:
                lambda_high = -1.0
        elif rate > 0.0:
            lambda_low = max(lambda_low, need / rate)
        else:
            lambda_high = min(lambda_high, need / rate)
    pieces = _envelopes(part, axis, q, lambda_low, lambda_high, method, tolerances)
    if limits.max_opening is not None:
        pieces = _clip_opening(pieces, limits.max_opening, part.size, tolerances)
    if limits.fingertip_radius is not None and limits.fingertip_radius > 0.0:
        pieces = _clip_near_edges(pieces, part, axis, q, limits.fingertip_radius,
                                  _face_boundaries(part), tolerances)
    if limits.pad_clearance is not None and limits.pad_clearance > 0.0:
        pieces = _clip_near_edges(pieces, part, axis, q, limits.pad_clearance,
                                  _concave_boundaries(part, tolerances), tolerances)
    return _family_from_pieces(pieces, axis, q, com, part, tolerances)


def _checked_axis(axis, s, q):
    """Return the given grasp axis as a float array, if a unit vector orthogonal to s and q."""
    axis = np.asarray(axis, dtype=np.float64)
    if axis.shape != (3,) or not np.all(np.isfinite(axis)) or \
            abs(float(axis @ axis) - 1.0) > 1e-9 or abs(float(axis @ s)) > 1e-9 or \
            abs(float(axis @ q)) > 1e-9:
        raise InvalidArgumentError(f'grasp axis must be a unit vector orthogonal to the start '
                                   f'normal and the configuration, got {axis.tolist()!r}')
    return axis


@dataclass
class _Pieces:
    """Envelope pieces: elementary lambda-intervals with their extreme segments' lines."""

    bounds: np.ndarray      # (p, 2)
    upper: np.ndarray       # (p, 2) t = a + b lambda
    lower: np.ndarray       # (p, 2)
    face_upper: np.ndarray  # (p,)
    face_lower: np.ndarray
    mu_upper: np.ndarray
    mu_lower: np.ndarray

    def select(self, rows, bounds):
        return _Pieces(bounds, self.upper[rows], self.lower[rows], self.face_upper[rows],
                       self.face_lower[rows], self.mu_upper[rows], self.mu_lower[rows])


def _empty_pieces():
    return _Pieces(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int),
                   np.zeros(0, int), np.zeros(0), np.zeros(0))


ENVELOPE_METHODS = ('auto', 'sweep', 'star')


def _envelopes(part, axis, q, lambda_low, lambda_high, method, tolerances):
    if lambda_high <= lambda_low:
        return _empty_pieces()
    relative = part.relative_vertices
    length = tolerances.interval_length * part.size
    plane_tol = tolerances.plane_distance * part.size
    if method == 'star' or (method == 'auto' and part.star_shaped):
        ok, result = star_envelopes(relative, part.triangles, part.triangle_normals,
                                    part.triangle_face, part.triangle_neighbours, axis, q,
                                    plane_tol, lambda_low, lambda_high, length)
        if ok:
            return _Pieces(*result)
    segments = section_segments(relative, part.triangles, part.triangle_normals,
                                part.triangle_face, axis, q, plane_tol)
    if len(segments[0]) == 0:
        return _empty_pieces()
    return _Pieces(*sweep_envelopes(*segments, lambda_low, lambda_high, length, length))


def _clip_opening(pieces, max_opening, size, tolerances):
    """Keep the part of each piece where the jaw opening t_upper - t_lower <= max_opening."""
    a = pieces.upper[:, 0] - pieces.lower[:, 0]
    b = pieces.upper[:, 1] - pieces.lower[:, 1]
    lo, hi = pieces.bounds[:, 0].copy(), pieces.bounds[:, 1].copy()
    with np.errstate(divide='ignore', invalid='ignore'):
        crossing = (max_opening - a) / b
    rising = b > 0
    falling = b < 0
    hi = np.where(rising, np.minimum(hi, crossing), hi)
    lo = np.where(falling, np.maximum(lo, crossing), lo)
    flat_too_wide = (b == 0) & (a > max_opening)
    keep = (hi - lo > tolerances.interval_length * size) & ~flat_too_wide
    return pieces.select(np.flatnonzero(keep), np.column_stack([lo, hi])[keep])


def _clip_near_edges(pieces, part, axis, q, radius, boundary, tolerances):
    """Remove the lambda where a contact is closer than ``radius`` to the edges ``boundary``."""
    rows, bounds = [], []
    for index in range(len(pieces.bounds)):
        allowed = [tuple(pieces.bounds[index])]
        for line, face in ((pieces.upper[index], pieces.face_upper[index]),
                           (pieces.lower[index], pieces.face_lower[index])):
            # Contact p(lambda) = c + (a0 + a1 lambda) axis - lambda q.
            origin = part.com + line[0] * axis
            direction = line[1] * axis - q
            for lo, hi in _capsule_hits(origin, direction, boundary[face], radius):
                allowed = _subtract(allowed, lo, hi)
        for lo, hi in allowed:
            if hi - lo > tolerances.interval_length * part.size:
                rows.append(index)
                bounds.append((lo, hi))
    if not rows:
        return _empty_pieces()
    return pieces.select(np.array(rows), np.array(bounds, dtype=np.float64))


def _face_boundaries(part):
    """Per planar face, its boundary edges as (e, 2, 3) arrays."""
    edges = part.triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    faces = np.repeat(part.triangle_face, 3)
    key = np.sort(edges, axis=1)
    records = np.column_stack([key, faces])
    _, inverse, counts = np.unique(records, axis=0, return_inverse=True, return_counts=True)
    on_boundary = counts[inverse.reshape(-1)] == 1
    result = {}
    for face in range(part.n_faces):
        chosen = edges[on_boundary & (faces == face)]
        result[face] = part.vertices[chosen]
    return result


def _concave_boundaries(part, tolerances):
    """
    Per planar face, its concave boundary edges as (e, 2, 3) arrays.

    An edge is concave for a face when the triangle across it, of another face, has its third
    vertex in front of the face (above its plane, outside the part): the part stands there in
    the way of a pad pressing the face. Computed once per part.
    """
    rise = tolerances.coplanar_distance * part.size
    cached = _CONCAVE.get((id(part), rise))
    if cached is not None and cached[0] is part:
        return cached[1]
    triangles = part.triangles
    across = {}
    for index, triangle in enumerate(triangles):
        for k in range(3):
            a, b = int(triangle[k]), int(triangle[(k + 1) % 3])
            across.setdefault((min(a, b), max(a, b)), []).append((index, int(triangle[k - 1])))
    result = {face: [] for face in range(part.n_faces)}
    for (a, b), sides in across.items():
        for index, _ in sides:
            face = int(part.triangle_face[index])
            normal, on_face = part.face_normals[face], part.vertices[a]
            for other, apex in sides:
                if other != index and int(part.triangle_face[other]) != face and \
                        float((part.vertices[apex] - on_face) @ normal) > rise:
                    result[face].append((part.vertices[a], part.vertices[b]))
                    break
    boundary = {face: np.array(edges, dtype=np.float64).reshape(-1, 2, 3)
                for face, edges in result.items()}
    if len(_CONCAVE) > 64:
        _CONCAVE.clear()
    _CONCAVE[id(part), rise] = (part, boundary)
    return boundary


# (id(part), rise tolerance) -> (part, its concave boundaries): a part model is immutable
_CONCAVE = {}

# The most concave edges a part may have for pad_clearance to be affordable: each grasp family
# is clipped against every concave edge of its two faces. The T-profile has 4, the
# differential's arm 1,600 (a seated matrix in about 3 s), its pinion's tessellated teeth
# 20,445 (many minutes).
MAX_CONCAVE_EDGES = 2000


def concave_edge_count(part) -> int:
    """Return how many concave boundary edges the part's faces have (see pad_clearance)."""
    return sum(len(edges) for edges in _concave_boundaries(part, DEFAULT_TOLERANCES).values())


def _capsule_hits(origin, direction, edges, radius):
    """Lambda-intervals where origin + lambda * direction is within ``radius`` of an edge."""
    hits = []
    dd = float(direction @ direction)
    for e0, e1 in edges:
        candidates = []
        for centre in (e0, e1):
            offset = origin - centre
            b = float(offset @ direction)
            c = float(offset @ offset) - radius ** 2
            disc = b * b - dd * c
            if disc >= 0.0:
                root = np.sqrt(disc)
                candidates.append(((-b - root) / dd, (-b + root) / dd))
        axis_e = e1 - e0
        length2 = float(axis_e @ axis_e)
        if length2 > 0.0:
            unit = axis_e / np.sqrt(length2)
            perp_dir = direction - (direction @ unit) * unit
            perp_org = (origin - e0) - ((origin - e0) @ unit) * unit
            a2 = float(perp_dir @ perp_dir)
            b2 = float(perp_org @ perp_dir)
            c2 = float(perp_org @ perp_org) - radius ** 2
            if a2 > 0.0:
                disc = b2 * b2 - a2 * c2
                if disc >= 0.0:
                    root = np.sqrt(disc)
                    lo, hi = (-b2 - root) / a2, (-b2 + root) / a2
                    # Restrict to the cylinder's length.
                    s_org = float((origin - e0) @ unit)
                    s_dir = float(direction @ unit)
                    length = np.sqrt(length2)
                    if abs(s_dir) > 0.0:
                        s_lo, s_hi = sorted(((0.0 - s_org) / s_dir, (length - s_org) / s_dir))
                        lo, hi = max(lo, s_lo), min(hi, s_hi)
                    elif not 0.0 <= s_org <= length:
                        lo, hi = 1.0, 0.0
                    if hi > lo:
                        candidates.append((lo, hi))
            elif c2 <= 0.0:
                s_org = float((origin - e0) @ unit)
                s_dir = float(direction @ unit)
                if abs(s_dir) > 0.0:
                    candidates.append(tuple(sorted(((0.0 - s_org) / s_dir,
                                                    (np.sqrt(length2) - s_org) / s_dir))))
        if candidates:
            hits.append((min(c[0] for c in candidates), max(c[1] for c in candidates)))
    return hits


def _subtract(intervals, lo, hi):
    result = []
    for a, b in intervals:
        if hi <= a or lo >= b:
            result.append((a, b))
            continue
        if lo > a:
            result.append((a, lo))
        if hi < b:
            result.append((hi, b))
    return result


def _family_from_pieces(pieces, axis, q, com, part, tolerances):
    bounds = pieces.bounds
    if len(bounds) == 0:
        return GraspFamily(axis=axis, configuration=q, interval_bounds=np.zeros((0, 2)),
                           interval_faces=np.zeros((0, 2), np.int64), interval_mu=np.zeros(0),
                           piece_bounds=bounds, upper_line=pieces.upper,
                           lower_line=pieces.lower, com=com)
    required = np.maximum(pieces.mu_upper, pieces.mu_lower)
    faces = np.column_stack([pieces.face_upper, pieces.face_lower]).astype(np.int64)
    # Merge consecutive pieces touching the same two faces without a gap.
    same = np.zeros(len(bounds), bool)
    same[1:] = (faces[1:, 0] == faces[:-1, 0]) & (faces[1:, 1] == faces[:-1, 1]) & \
        (bounds[1:, 0] == bounds[:-1, 1])
    starts = np.flatnonzero(~same)
    ends = np.empty(len(starts), np.int64)
    ends[:-1] = starts[1:] - 1
    ends[-1] = len(bounds) - 1
    return GraspFamily(axis=axis, configuration=q,
                       interval_bounds=np.column_stack([bounds[starts, 0], bounds[ends, 1]]),
                       interval_faces=faces[starts], interval_mu=required[starts],
                       piece_bounds=bounds, upper_line=pieces.upper, lower_line=pieces.lower,
                       com=com)
