"""Compiled kernels of the grasp-plane section and its visible envelopes (paper Sec. V,
steps 2-3), used by grasp_plane.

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


@njit(cache=True)
def section_segments(relative, triangles, normals, faces, axis, q, plane_tol):
    """Segments of the section A n P in plane coordinates.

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


@njit(cache=True)
def sweep_envelopes(l0, t0, l1, t1, face, mu, lambda_low, lambda_high, min_length, tie):
    """Upper and lower envelopes over elementary intervals inside [lambda_low, lambda_high].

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
