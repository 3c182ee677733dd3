"""Grasp plane, its section with the part, and the visible envelopes (paper Sec. IV-V).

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
from typing import Optional, Tuple

import numpy as np

from .errors import InvalidArgumentError
from .part_model import PartModel
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['GripperLimits', 'GraspInterval', 'GraspFamily', 'Grasp', 'axis_direction',
           'grasp_family', 'friction_required']


@dataclass(frozen=True)
class GripperLimits:
    """Limits of a real gripper beyond the paper's ideal point fingers; None = no limit.

    Lengths in the part's units.
    """

    max_opening: Optional[float] = None      # largest distance between the two contacts
    fingertip_radius: Optional[float] = None  # each contact at least this far from its face's edges
    min_axis_height: Optional[float] = None  # axis height above the table in the start pose

    def __post_init__(self):
        for name in ('max_opening', 'fingertip_radius', 'min_axis_height'):
            value = getattr(self, name)
            if value is not None and (not np.isfinite(value) or value < 0.0):
                raise InvalidArgumentError(f'gripper limit {name} must be a non-negative finite '
                                           f'number or None, got {value!r}')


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
    """One pivot grasp: contacts on the line c + t a - lambda q.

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
    """All accessible pivot grasps for one (s, q): the merged intervals and the envelopes.

    piece_bounds : (p, 2) float     elementary lambda-intervals of the envelopes
    upper_line, lower_line : (p, 2) float   t = t0 + slope * lambda on each piece
    """

    axis: np.ndarray
    configuration: np.ndarray
    intervals: Tuple[GraspInterval, ...]
    piece_bounds: np.ndarray = field(repr=False)
    upper_line: np.ndarray = field(repr=False)
    lower_line: np.ndarray = field(repr=False)
    com: np.ndarray = field(repr=False)

    @property
    def accessible(self) -> bool:
        return bool(self.intervals)

    @property
    def required_mu(self) -> float:
        """Smallest friction coefficient of any accessible grasp; inf when there is none."""
        return min((i.required_mu for i in self.intervals), default=float('inf'))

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
        """The least-friction grasp, at the midpoint of the longest contiguous run of
        least-friction intervals (largest positional tolerance); None if no grasp exists."""
        if not self.intervals:
            return None
        best = self.required_mu
        threshold = best + tolerances.friction * max(1.0, best)
        runs, previous_good = [], False
        for interval in self.intervals:
            good = interval.required_mu <= threshold
            if good and previous_good and runs[-1][-1].lambda_max >= interval.lambda_min:
                runs[-1].append(interval)
            elif good:
                runs.append([interval])
            previous_good = good
        run = max(runs, key=lambda r: r[-1].lambda_max - r[0].lambda_min)
        middle = 0.5 * (run[0].lambda_min + run[-1].lambda_max)
        chosen = next(i for i in run if i.lambda_min <= middle <= i.lambda_max)
        positive, negative = self.contacts_at(middle)
        return Grasp(contact_positive=positive, contact_negative=negative, axis=self.axis,
                     configuration=self.configuration, hang_distance=float(middle),
                     interval=GraspInterval(run[0].lambda_min, run[-1].lambda_max,
                                            chosen.face_positive, chosen.face_negative,
                                            chosen.required_mu),
                     required_mu=float(chosen.required_mu))


def axis_direction(start_normal, configuration, tolerances: Tolerances = DEFAULT_TOLERANCES):
    """a = (s x q)/|s x q| (Eq. 1), or None when s and q are parallel or anti-parallel."""
    axis = np.cross(start_normal, configuration)
    norm = float(np.linalg.norm(axis))
    if norm <= tolerances.parallel_sine:
        return None
    return axis / norm


def friction_required(normals, axis) -> np.ndarray:
    """mu = tan(angle between the contact normal and the axis) = |n x a| / |n . a|.

    normals : (k, 3) float unit;  axis : (3,) float unit. inf where the face contains a.
    The cross-product form keeps full precision near mu = 0, where sqrt(1 - (n . a)^2)
    would lose half the digits.
    """
    normals = np.atleast_2d(np.asanyarray(normals, dtype=np.float64))
    along = np.abs(normals @ axis)
    across = np.linalg.norm(np.cross(normals, axis), axis=1)
    with np.errstate(divide='ignore'):
        return np.where(along > 0.0, across / np.maximum(along, 1e-300), np.inf)


def grasp_family(part: PartModel, start_normal, configuration,
                 limits: GripperLimits = NO_LIMITS, start_com_height: Optional[float] = None,
                 tolerances: Tolerances = DEFAULT_TOLERANCES) -> Optional[GraspFamily]:
    """Every accessible pivot grasp from pose ``start_normal`` pivoting to ``configuration``.

    start_normal, configuration : (3,) float unit vectors (s and q)
    ``start_com_height`` is needed only for ``limits.min_axis_height``.
    Returns None when s and q are parallel or anti-parallel (no single pivot axis).
    """
    s = np.asarray(start_normal, dtype=np.float64)
    q = np.asarray(configuration, dtype=np.float64)
    axis = axis_direction(s, q, tolerances)
    if axis is None:
        return None
    com = part.com
    segments = _section_segments(part, axis, q, tolerances)
    lambda_low, lambda_high = 0.0, np.inf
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
    pieces = _envelopes(segments, lambda_low, lambda_high, part.size, tolerances)
    if limits.max_opening is not None:
        pieces = _clip_opening(pieces, limits.max_opening, part.size, tolerances)
    if limits.fingertip_radius is not None and limits.fingertip_radius > 0.0:
        pieces = _clip_fingertip(pieces, part, axis, q, limits.fingertip_radius, tolerances)
    return _family_from_pieces(pieces, axis, q, com, part, tolerances)


def _section_segments(part, axis, q, tolerances):
    """Segments of A n P in plane coordinates; per segment (lambda0, t0, lambda1, t1, face, mu)."""
    relative = part.vertices - part.com
    plane_normal = np.cross(axis, q)
    height = relative @ plane_normal
    height[np.abs(height) <= tolerances.plane_distance * part.size] = 0.0
    t_coord = relative @ axis
    l_coord = -(relative @ q)
    tri = part.triangles
    h = height[tri]
    side = np.sign(h)
    touched = ~((side > 0).all(axis=1) | (side < 0).all(axis=1))
    tri, h, side = tri[touched], h[touched], side[touched]
    triangle_ids = np.flatnonzero(touched)
    # Candidate points: 3 edge crossings then 3 vertices lying in the plane.
    start, end = [0, 1, 2], [1, 2, 0]
    crossing = side[:, start] * side[:, end] < 0
    with np.errstate(divide='ignore', invalid='ignore'):
        fraction = np.where(crossing, h[:, start] / (h[:, start] - h[:, end]), 0.0)
    point_l = np.concatenate([
        l_coord[tri[:, start]] + fraction * (l_coord[tri[:, end]] - l_coord[tri[:, start]]),
        l_coord[tri]], axis=1)
    point_t = np.concatenate([
        t_coord[tri[:, start]] + fraction * (t_coord[tri[:, end]] - t_coord[tri[:, start]]),
        t_coord[tri]], axis=1)
    valid = np.concatenate([crossing, side == 0], axis=1)
    count = valid.sum(axis=1)
    pair_rows = np.flatnonzero(count == 2)
    order = np.argsort(~valid[pair_rows], axis=1, kind='stable')[:, :2]
    first, second = order[:, 0], order[:, 1]
    l0 = point_l[pair_rows, first]
    t0 = point_t[pair_rows, first]
    l1 = point_l[pair_rows, second]
    t1 = point_t[pair_rows, second]
    owner = triangle_ids[pair_rows]
    # Triangles lying in the plane contribute their three edges.
    flat_rows = np.flatnonzero(count == 3)
    if len(flat_rows):
        ft = tri[flat_rows]
        l0 = np.concatenate([l0, l_coord[ft[:, start]].ravel()])
        t0 = np.concatenate([t0, t_coord[ft[:, start]].ravel()])
        l1 = np.concatenate([l1, l_coord[ft[:, end]].ravel()])
        t1 = np.concatenate([t1, t_coord[ft[:, end]].ravel()])
        owner = np.concatenate([owner, np.repeat(triangle_ids[flat_rows], 3)])
    swap = l1 < l0
    l0, l1 = np.where(swap, l1, l0), np.where(swap, l0, l1)
    t0, t1 = np.where(swap, t1, t0), np.where(swap, t0, t1)
    # Segments parallel to the axis occupy no lambda-interval. Short segments stay: one may
    # be the extreme of its pieces; only measure-zero pieces are dropped, in _envelopes.
    keep = (l1 - l0) > 0.0
    l0, t0, l1, t1, owner = l0[keep], t0[keep], l1[keep], t1[keep], owner[keep]
    mu = friction_required(part.triangle_normals[owner], axis)
    return l0, t0, l1, t1, part.triangle_face[owner], mu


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


def _envelopes(segments, lambda_low, lambda_high, size, tolerances):
    l0, t0, l1, t1, face, mu = segments
    if len(l0) == 0 or lambda_high <= lambda_low:
        return _empty_pieces()
    # Clip to the admissible lambda window, keeping the segments' lines.
    slope = (t1 - t0) / (l1 - l0)
    intercept = t0 - slope * l0
    lo = np.maximum(l0, lambda_low)
    hi = np.minimum(l1, lambda_high)
    keep = hi > lo
    lo, hi, slope, intercept, face, mu = lo[keep], hi[keep], slope[keep], intercept[keep], \
        face[keep], mu[keep]
    if len(lo) == 0:
        return _empty_pieces()
    breaks = np.unique(np.concatenate([lo, hi]))
    first = np.searchsorted(breaks, lo)
    last = np.searchsorted(breaks, hi)
    span = last - first
    segment_of = np.repeat(np.arange(len(lo)), span)
    piece_of = np.arange(span.sum()) - np.repeat(np.cumsum(span) - span, span) + \
        np.repeat(first, span)
    middle = 0.5 * (breaks[piece_of] + breaks[piece_of + 1])
    t_mid = intercept[segment_of] + slope[segment_of] * middle
    # Extreme segment per piece; ties (a segment shared by two triangles) go to the lower mu.
    order = np.lexsort((mu[segment_of], -t_mid, piece_of))
    piece_sorted = piece_of[order]
    head = np.flatnonzero(np.r_[True, piece_sorted[1:] != piece_sorted[:-1]])
    top = segment_of[order[head]]
    pieces = piece_sorted[head]
    order = np.lexsort((mu[segment_of], t_mid, piece_of))
    bottom = segment_of[order[head]]
    bounds = np.column_stack([breaks[pieces], breaks[pieces + 1]])
    result = _Pieces(bounds, np.column_stack([intercept[top], slope[top]]),
                     np.column_stack([intercept[bottom], slope[bottom]]),
                     face[top], face[bottom], mu[top], mu[bottom])
    middle = bounds.mean(axis=1)
    width = (result.upper[:, 0] - result.lower[:, 0]) + \
        (result.upper[:, 1] - result.lower[:, 1]) * middle
    # Measure-zero pieces (shorter than the tolerance) and lines grazing the part are no grasps.
    useful = (width > tolerances.interval_length * size) & \
        (bounds[:, 1] - bounds[:, 0] > tolerances.interval_length * size)
    return result.select(np.flatnonzero(useful), bounds[useful])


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


def _clip_fingertip(pieces, part, axis, q, radius, tolerances):
    """Remove the lambda where a contact is closer than ``radius`` to its face's edges."""
    boundary = _face_boundaries(part)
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
    required = np.maximum(pieces.mu_upper, pieces.mu_lower)
    intervals = []
    for index in range(len(bounds)):
        lo, hi = float(bounds[index, 0]), float(bounds[index, 1])
        faces = (int(pieces.face_upper[index]), int(pieces.face_lower[index]))
        if intervals and (intervals[-1].face_positive, intervals[-1].face_negative) == faces \
                and intervals[-1].lambda_max == lo:
            previous = intervals[-1]
            intervals[-1] = GraspInterval(previous.lambda_min, hi, *faces, previous.required_mu)
        else:
            intervals.append(GraspInterval(lo, hi, *faces, float(required[index])))
    return GraspFamily(axis=axis, configuration=q, intervals=tuple(intervals),
                       piece_bounds=bounds, upper_line=pieces.upper, lower_line=pieces.lower,
                       com=com)
