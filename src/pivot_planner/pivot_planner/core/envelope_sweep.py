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
Compiled kernels of the grasp-plane section and its visible envelopes.

Paper Sec. V, steps 2-3; used by grasp_plane.

Plane coordinates: for a point x, t = (x - c) . a along the axis and lambda = -(x - c) . q
down from the COG; h = (x - c) . (a x q) is the signed distance to the grasp plane.

General path, O(n log n): every triangle cut by the plane gives one segment (lambda0, t0,
lambda1, t1). The sorted segment end points cut lambda into elementary intervals; a sweep
keeps the segments spanning the current interval and takes the largest and the smallest t
at its midpoint (no two boundary segments of a solid cross inside an interval, so that
segment is extreme over all of it).

Star-shaped path, O(n): when the part is star-shaped about c the section is one polygon
star-shaped about c = (t, lambda) = (0, 0). The upper envelope at height lambda is the
boundary point of least polar angle theta (from +t towards +lambda) whose ray reaches
that height; it is traced by walking the boundary once in increasing theta and keeping the
pieces where the height reaches a new maximum (the lower envelope likewise from theta = pi
down). The boundary order comes from the mesh's edge adjacency, not from sorting.
"""

import numpy as np
from numba import njit

__all__ = ['section_segments', 'sweep_envelopes', 'star_envelopes', 'edge_triangles']


@njit(cache=True)
def _plane_coordinates(relative, axis, q, plane_tol):
    n = relative.shape[0]
    w0 = axis[1] * q[2] - axis[2] * q[1]
    w1 = axis[2] * q[0] - axis[0] * q[2]
    w2 = axis[0] * q[1] - axis[1] * q[0]
    height = np.empty(n)
    t_coord = np.empty(n)
    l_coord = np.empty(n)
    for i in range(n):
        x, y, z = relative[i, 0], relative[i, 1], relative[i, 2]
        h = x * w0 + y * w1 + z * w2
        height[i] = 0.0 if abs(h) <= plane_tol else h
        t_coord[i] = x * axis[0] + y * axis[1] + z * axis[2]
        l_coord[i] = -(x * q[0] + y * q[1] + z * q[2])
    return height, t_coord, l_coord


@njit(cache=True)
def _contact_mu(normal, axis):
    along = abs(normal[0] * axis[0] + normal[1] * axis[1] + normal[2] * axis[2])
    cx = normal[1] * axis[2] - normal[2] * axis[1]
    cy = normal[2] * axis[0] - normal[0] * axis[2]
    cz = normal[0] * axis[1] - normal[1] * axis[0]
    across = np.sqrt(cx * cx + cy * cy + cz * cz)
    return np.inf if along == 0.0 else across / along


@njit(cache=True)
def _crossing(i, j, height, t_coord, l_coord):
    # Interpolate from the lower vertex index so both triangles of an edge get the same point.
    if j < i:
        i, j = j, i
    fraction = height[i] / (height[i] - height[j])
    return (l_coord[i] + fraction * (l_coord[j] - l_coord[i]),
            t_coord[i] + fraction * (t_coord[j] - t_coord[i]))


@njit(cache=True, nogil=True)
def section_segments(relative, triangles, normals, faces, axis, q, plane_tol):
    """
    Segments of the section A n P in plane coordinates.

    relative : (n, 3) float  vertices minus the COG;  triangles : (k, 3) int
    normals : (k, 3) float;  faces : (k,) int planar face of each triangle
    Returns lambda0, t0, lambda1, t1 (s,) float with lambda0 < lambda1, face (s,) int,
    mu (s,) float (friction a contact on the segment needs).
    """
    height, t_coord, l_coord = _plane_coordinates(relative, axis, q, plane_tol)
    k = triangles.shape[0]
    l0 = np.empty(3 * k)
    t0 = np.empty(3 * k)
    l1 = np.empty(3 * k)
    t1 = np.empty(3 * k)
    face = np.empty(3 * k, np.int64)
    mu = np.empty(3 * k)
    count = 0
    point_l = np.empty(6)
    point_t = np.empty(6)
    for j in range(k):
        a, b, c = triangles[j, 0], triangles[j, 1], triangles[j, 2]
        ha, hb, hc = height[a], height[b], height[c]
        if (ha > 0 and hb > 0 and hc > 0) or (ha < 0 and hb < 0 and hc < 0):
            continue
        zeros = (ha == 0) + (hb == 0) + (hc == 0)
        friction = _contact_mu(normals[j], axis)
        if zeros == 3:
            for u, v in ((a, b), (b, c), (c, a)):
                la, lb = l_coord[u], l_coord[v]
                if la == lb:
                    continue
                if la < lb:
                    l0[count], t0[count], l1[count], t1[count] = la, t_coord[u], lb, t_coord[v]
                else:
                    l0[count], t0[count], l1[count], t1[count] = lb, t_coord[v], la, t_coord[u]
                face[count] = faces[j]
                mu[count] = friction
                count += 1
            continue
        points = 0
        for u, v in ((a, b), (b, c), (c, a)):
            if height[u] * height[v] < 0.0:
                point_l[points], point_t[points] = _crossing(u, v, height, t_coord, l_coord)
                points += 1
        for u in (a, b, c):
            if height[u] == 0.0:
                point_l[points], point_t[points] = l_coord[u], t_coord[u]
                points += 1
        if points != 2 or point_l[0] == point_l[1]:
            continue
        if point_l[0] < point_l[1]:
            l0[count], t0[count], l1[count], t1[count] = point_l[0], point_t[0], point_l[1], \
                point_t[1]
        else:
            l0[count], t0[count], l1[count], t1[count] = point_l[1], point_t[1], point_l[0], \
                point_t[0]
        face[count] = faces[j]
        mu[count] = friction
        count += 1
    return l0[:count], t0[:count], l1[:count], t1[:count], face[:count], mu[:count]


@njit(cache=True, nogil=True)
def sweep_envelopes(l0, t0, l1, t1, face, mu, lambda_low, lambda_high, min_length, tie):
    """
    Upper and lower envelopes over elementary intervals inside [lambda_low, lambda_high].

    Returns bounds (p, 2), upper (p, 2) and lower (p, 2) lines (t = [0] + [1] lambda), and the
    upper / lower face and mu per piece; pieces shorter than min_length or where the line
    only grazes the part (width <= min_length) are left out.
    """
    n = l0.shape[0]
    lo = np.empty(n)
    hi = np.empty(n)
    slope = np.empty(n)
    intercept = np.empty(n)
    kept = 0
    index = np.empty(n, np.int64)
    for s in range(n):
        a = max(l0[s], lambda_low)
        b = min(l1[s], lambda_high)
        if b > a:
            lo[kept] = a
            hi[kept] = b
            slope[kept] = (t1[s] - t0[s]) / (l1[s] - l0[s])
            intercept[kept] = t0[s] - slope[kept] * l0[s]
            index[kept] = s
            kept += 1
    lo, hi, slope, intercept, index = lo[:kept], hi[:kept], slope[:kept], intercept[:kept], \
        index[:kept]
    breaks = np.unique(np.concatenate((lo, hi)))
    order = np.argsort(lo)
    m = max(len(breaks) - 1, 0)
    bounds = np.empty((m, 2))
    upper = np.empty((m, 2))
    lower = np.empty((m, 2))
    face_upper = np.empty(m, np.int64)
    face_lower = np.empty(m, np.int64)
    mu_upper = np.empty(m)
    mu_lower = np.empty(m)
    active = np.empty(kept, np.int64)
    n_active = 0
    cursor = 0
    pieces = 0
    for p in range(m):
        b0, b1 = breaks[p], breaks[p + 1]
        alive = 0
        for r in range(n_active):
            if hi[active[r]] > b0:
                active[alive] = active[r]
                alive += 1
        n_active = alive
        while cursor < kept and lo[order[cursor]] <= b0:
            active[n_active] = order[cursor]
            n_active += 1
            cursor += 1
        if n_active == 0 or b1 - b0 <= min_length:
            continue
        middle = 0.5 * (b0 + b1)
        top = -1
        bottom = -1
        t_top = -np.inf
        t_bottom = np.inf
        for r in range(n_active):
            s = active[r]
            value = intercept[s] + slope[s] * middle
            friction = mu[index[s]]
            # Within ``tie`` the segments coincide (an edge shared by two faces): the face
            # needing less friction is the contact.
            if top < 0 or value > t_top + tie or (value >= t_top - tie and
                                                  friction < mu[index[top]]):
                top = s
                t_top = value
            if bottom < 0 or value < t_bottom - tie or (value <= t_bottom + tie and
                                                        friction < mu[index[bottom]]):
                bottom = s
                t_bottom = value
        if t_top - t_bottom <= min_length:
            continue
        bounds[pieces, 0], bounds[pieces, 1] = b0, b1
        upper[pieces, 0], upper[pieces, 1] = intercept[top], slope[top]
        lower[pieces, 0], lower[pieces, 1] = intercept[bottom], slope[bottom]
        face_upper[pieces] = face[index[top]]
        face_lower[pieces] = face[index[bottom]]
        mu_upper[pieces] = mu[index[top]]
        mu_lower[pieces] = mu[index[bottom]]
        pieces += 1
    return (bounds[:pieces], upper[:pieces], lower[:pieces], face_upper[:pieces],
            face_lower[:pieces], mu_upper[:pieces], mu_lower[:pieces])


def edge_triangles(triangles):
    """
    Neighbour across each triangle edge: (k, 3) int, -1 where the edge has no partner.

    Edge e of triangle j runs from triangles[j, e] to triangles[j, (e + 1) % 3].
    """
    triangles = np.asarray(triangles, dtype=np.int64)
    k = len(triangles)
    start = triangles.reshape(-1)
    end = triangles[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(start, end) * (int(triangles.max()) + 1) + np.maximum(start, end)
    order = np.argsort(key, kind='stable')
    sorted_key = key[order]
    neighbours = np.full(3 * k, -1, dtype=np.int64)
    pair = np.flatnonzero(sorted_key[1:] == sorted_key[:-1])
    # Only edges shared by exactly two triangles get a partner.
    single = np.ones(len(pair), bool)
    if len(pair) > 1:
        single &= np.r_[True, pair[1:] != pair[:-1] + 1] & np.r_[pair[:-1] + 1 != pair[1:], True]
    pair = pair[single]
    a, b = order[pair], order[pair + 1]
    neighbours[a] = b // 3
    neighbours[b] = a // 3
    return neighbours.reshape(k, 3)


@njit(cache=True)
def _empty_result():
    return (np.empty((0, 2)), np.empty((0, 2)), np.empty((0, 2)), np.empty(0, np.int64),
            np.empty(0, np.int64), np.empty(0), np.empty(0))


@njit(cache=True)
def _record_chain(order_l, order_t, order_tri, count, start, step, cap_l, out_bounds,
                  out_line, out_tri):
    """Running-maximum walk of the boundary: pieces of the envelope in ascending lambda."""
    best = 0.0
    pieces = 0
    index = start
    for _ in range(count):
        nxt = (index + step) % count
        la, ta = order_l[index], order_t[index]
        lb, tb = order_l[nxt], order_t[nxt]
        triangle = order_tri[nxt] if step == 1 else order_tri[index]
        if lb > best:
            low = max(best, la, 0.0)
            slope = (tb - ta) / (lb - la)
            out_bounds[pieces, 0] = low
            out_bounds[pieces, 1] = lb
            out_line[pieces, 0] = ta - slope * la
            out_line[pieces, 1] = slope
            out_tri[pieces] = triangle
            pieces += 1
            best = lb
        if lb >= cap_l:
            break
        index = nxt
    return pieces


@njit(cache=True, nogil=True)
def star_envelopes(relative, triangles, normals, faces, neighbours, axis, q, plane_tol,
                   lambda_low, lambda_high, min_length):
    """
    Envelopes of a section star-shaped about the COG in one walk of its boundary.

    Returns (ok, result) where result has the layout of sweep_envelopes. ok is False for a
    degenerate plane (a vertex in it, an open edge, several loops, or a boundary that is not
    monotone in polar angle); the caller then takes the general path.
    """
    height, t_coord, l_coord = _plane_coordinates(relative, axis, q, plane_tol)
    for i in range(height.shape[0]):
        if height[i] == 0.0:
            return False, _empty_result()
    k = triangles.shape[0]
    first = -1
    crossings = 0
    for j in range(k):
        ha, hb, hc = height[triangles[j, 0]], height[triangles[j, 1]], height[triangles[j, 2]]
        if not ((ha > 0 and hb > 0 and hc > 0) or (ha < 0 and hb < 0 and hc < 0)):
            crossings += 1
            if first < 0:
                first = j
    if crossings == 0:
        return True, _empty_result()
    point_l = np.empty(crossings)
    point_t = np.empty(crossings)
    point_tri = np.empty(crossings, np.int64)
    j = first
    entry = -1
    for e in range(3):
        if height[triangles[j, e]] * height[triangles[j, (e + 1) % 3]] < 0.0:
            entry = e
            break
    for step in range(crossings):
        exit_edge = -1
        for e in range(3):
            if e != entry and height[triangles[j, e]] * height[triangles[j, (e + 1) % 3]] < 0.0:
                exit_edge = e
        u, v = triangles[j, exit_edge], triangles[j, (exit_edge + 1) % 3]
        point_l[step], point_t[step] = _crossing(u, v, height, t_coord, l_coord)
        # Segment 'step' runs from point step-1 to point step inside triangle j.
        point_tri[step] = j
        nb = neighbours[j, exit_edge]
        if nb < 0:
            return False, _empty_result()
        entry = -1
        for e in range(3):
            a, b = triangles[nb, e], triangles[nb, (e + 1) % 3]
            if (a == u and b == v) or (a == v and b == u):
                entry = e
        j = nb
        if j == first and step < crossings - 1:
            return False, _empty_result()
    if j != first:
        return False, _empty_result()
    # Orientation and monotonicity of the polar angle around the COG.
    total = 0.0
    sign = 0.0
    for i in range(crossings):
        previous = (i - 1) % crossings
        turn = np.arctan2(point_l[i], point_t[i]) - np.arctan2(point_l[previous],
                                                               point_t[previous])
        if turn > np.pi:
            turn -= 2 * np.pi
        elif turn <= -np.pi:
            turn += 2 * np.pi
        if turn == 0.0 or (sign != 0.0 and turn * sign < 0.0):
            return False, _empty_result()
        sign = 1.0 if turn > 0 else -1.0
        total += turn
    if abs(abs(total) - 2 * np.pi) > 1e-6:
        return False, _empty_result()
    # Reorder so that the polar angle increases; segment i joins point i-1 and point i.
    order_l = np.empty(crossings)
    order_t = np.empty(crossings)
    order_tri = np.empty(crossings, np.int64)
    for i in range(crossings):
        if sign > 0:
            order_l[i], order_t[i], order_tri[i] = point_l[i], point_t[i], point_tri[i]
        else:
            r = crossings - 1 - i
            order_l[i], order_t[i] = point_l[r], point_t[r]
            # Reversed, the segment between new points i-1 and i is old segment r + 1.
            order_tri[i] = point_tri[(r + 1) % crossings]
    # The walk from theta = 0 (lambda turns positive with t > 0) to theta = pi.
    start = -1
    finish = -1
    for i in range(crossings):
        nxt = (i + 1) % crossings
        la, lb = order_l[i], order_l[nxt]
        if (la < 0.0 <= lb) or (la > 0.0 >= lb):
            t_axis = order_t[i] + (order_t[nxt] - order_t[i]) * (0.0 - la) / (lb - la)
            if la < 0.0 <= lb and t_axis > 0.0:
                start = i
            if la > 0.0 >= lb and t_axis < 0.0:
                finish = nxt
    if start < 0 or finish < 0:
        return False, _empty_result()
    peak = 0.0
    for i in range(crossings):
        peak = max(peak, order_l[i])
    up_bounds = np.empty((crossings, 2))
    up_line = np.empty((crossings, 2))
    up_tri = np.empty(crossings, np.int64)
    down_bounds = np.empty((crossings, 2))
    down_line = np.empty((crossings, 2))
    down_tri = np.empty(crossings, np.int64)
    n_up = _record_chain(order_l, order_t, order_tri, crossings, start, 1, peak, up_bounds,
                         up_line, up_tri)
    n_down = _record_chain(order_l, order_t, order_tri, crossings, finish, -1, peak,
                           down_bounds, down_line, down_tri)
    # Merge the two ascending piece lists into common elementary intervals.
    capacity = n_up + n_down
    bounds = np.empty((capacity, 2))
    upper = np.empty((capacity, 2))
    lower = np.empty((capacity, 2))
    face_upper = np.empty(capacity, np.int64)
    face_lower = np.empty(capacity, np.int64)
    mu_upper = np.empty(capacity)
    mu_lower = np.empty(capacity)
    a = 0
    b = 0
    low = 0.0
    pieces = 0
    while a < n_up and b < n_down:
        high = min(up_bounds[a, 1], down_bounds[b, 1])
        lo = max(low, lambda_low)
        hi = min(high, lambda_high)
        if hi - lo > min_length:
            middle = 0.5 * (lo + hi)
            width = (up_line[a, 0] + up_line[a, 1] * middle) - \
                (down_line[b, 0] + down_line[b, 1] * middle)
            if width > min_length:
                bounds[pieces, 0], bounds[pieces, 1] = lo, hi
                upper[pieces, 0], upper[pieces, 1] = up_line[a, 0], up_line[a, 1]
                lower[pieces, 0], lower[pieces, 1] = down_line[b, 0], down_line[b, 1]
                face_upper[pieces] = faces[up_tri[a]]
                face_lower[pieces] = faces[down_tri[b]]
                mu_upper[pieces] = _contact_mu(normals[up_tri[a]], axis)
                mu_lower[pieces] = _contact_mu(normals[down_tri[b]], axis)
                pieces += 1
        low = high
        if up_bounds[a, 1] <= high:
            a += 1
        if down_bounds[b, 1] <= high:
            b += 1
    return True, (bounds[:pieces], upper[:pieces], lower[:pieces], face_upper[:pieces],
                  face_lower[:pieces], mu_upper[:pieces], mu_lower[:pieces])
