"""Grasp quality Q: the epsilon metric (Appendix E, Sec. III-D-1; Ferrari and Canny 1992).

Q is the smallest distance from the origin of the wrench space to the boundary of the
convex hull of the contacts' friction-cone wrenches: Q > 0 exactly when the origin lies
strictly inside the hull (force closure); Q <= 0 otherwise.

Conventions (documented choices, the seed fixes neither):

* **Friction cone**: each contact's Coulomb cone (coefficient ``mu``, default 0.5) is
  discretised by ``n_edges`` (default 8) edge forces ``f_j = u + mu (cos a_j t1 + sin a_j t2)``,
  ``a_j = 2 pi j / n_edges``, where ``u`` is the unit force direction (into the object:
  minus the outward surface normal) and ``t1, t2`` a tangent basis. The normal component of
  every edge is 1 (unit normal force per contact, the L-infinity-per-contact variant).
* **Torque scaling**: a wrench is ``[f, (p - c) x f / L]``: torques about the object's
  centre ``c`` (default: the contacts' mean) divided by a characteristic length ``L``
  (default: the largest distance of a contact from ``c``; the planner passes the object's
  radius of gyration-like size, the largest distance of a cloud point from its centroid),
  so forces and torques are commensurate and Q is independent of the object's scale.

Two computations that agree:

* ``epsilon_qhull``: the reference, scipy's ``ConvexHull`` (qhull) on the wrenches:
  ``Q = min over facets of -offset`` (qhull's facet planes ``a.x + offset <= 0``, unit ``a``);
  a degenerate (lower-dimensional) hull is not force closure: Q = 0.
* ``epsilon_quality``: the fast exact path (numba). The wrenches of one contact lie in one
  2-flat (its polygon of edge forces, mapped linearly into R^6), so a facet of the hull
  meets each contact's polygon in a face of it (nothing, a vertex, an edge or the whole
  polygon) and is spanned by 6 affinely independent points from these faces: the
  candidates (edge, edge, edge), (polygon, edge, vertex) and (polygon, polygon, -) in every
  order of the three contacts, 899 hyperplanes for 8-edge cones. A candidate that has every
  wrench on one side is a facet; Q is the smallest signed offset over them, the same
  number qhull gives (for contacts in general position; tests compare over thousands of
  random grasps). Before that, a quick rejection: if some direction ``u`` has
  ``u . w >= 0`` for every wrench (tried: the mean wrench, its force part, its torque
  part), the origin is not interior and ``Q = -min(u . w) / |u| <= 0`` is returned (the
  sign agrees with qhull; the value is only a bound of the origin's distance outside).
"""
from __future__ import annotations

import math

import numba
import numpy as np
from scipy.spatial import ConvexHull
from scipy.spatial import QhullError

#: Default Coulomb friction coefficient at a fingertip (the seed gives none; 0.5 is the
#: value the issue's tests use and the objects' default).
DEFAULT_MU = 0.5
#: Default friction-cone discretisation (edges per contact).
DEFAULT_EDGES = 8
#: |Q| below this is 0: the origin on the hull's boundary (not force closure). Both
#: computations round the same way (their floating-point noise there is ~1e-16).
ZERO_TOL = 1e-12


class QualityInputError(ValueError):
    """Contacts given to the quality metric have the wrong shape or non-finite values."""


def _check(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.ascontiguousarray(points, dtype=float)
    n = np.ascontiguousarray(normals, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise QualityInputError(f"contact points and normals must both be (m, 3) arrays; got {p.shape} and {n.shape}")
    if not (np.isfinite(p).all() and np.isfinite(n).all()):
        raise QualityInputError("contact points and normals must be finite")
    if np.any(np.linalg.norm(n, axis=1) < 1e-12):
        raise QualityInputError("every contact normal must be nonzero")
    return p, n


@numba.njit(cache=True)
def _wrenches_nb(points, normals, mu, n_edges, centre, length):
    """(m*E, 6) friction-cone edge wrenches; normals are outward, forces point inward."""
    m = points.shape[0]
    out = np.empty((m * n_edges, 6))
    for k in range(m):
        nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        ux, uy, uz = -nx / nn, -ny / nn, -nz / nn            # force direction, into the object
        # tangent basis: t1 = u x e (e the axis least aligned with u), t2 = u x t1
        ax, ay, az = abs(ux), abs(uy), abs(uz)
        if ax <= ay and ax <= az:
            ex, ey, ez = 1.0, 0.0, 0.0
        elif ay <= az:
            ex, ey, ez = 0.0, 1.0, 0.0
        else:
            ex, ey, ez = 0.0, 0.0, 1.0
        t1x, t1y, t1z = uy * ez - uz * ey, uz * ex - ux * ez, ux * ey - uy * ex
        tn = math.sqrt(t1x * t1x + t1y * t1y + t1z * t1z)
        t1x, t1y, t1z = t1x / tn, t1y / tn, t1z / tn
        t2x, t2y, t2z = uy * t1z - uz * t1y, uz * t1x - ux * t1z, ux * t1y - uy * t1x
        rx = points[k, 0] - centre[0]
        ry = points[k, 1] - centre[1]
        rz = points[k, 2] - centre[2]
        for j in range(n_edges):
            a = 2.0 * math.pi * j / n_edges
            c, s = mu * math.cos(a), mu * math.sin(a)
            fx = ux + c * t1x + s * t2x
            fy = uy + c * t1y + s * t2y
            fz = uz + c * t1z + s * t2z
            row = k * n_edges + j
            out[row, 0] = fx
            out[row, 1] = fy
            out[row, 2] = fz
            out[row, 3] = (ry * fz - rz * fy) / length
            out[row, 4] = (rz * fx - rx * fz) / length
            out[row, 5] = (rx * fy - ry * fx) / length
    return out


@numba.njit(cache=True)
def _plane_value(w, idx, tol):
    """Signed offset of the supporting hyperplane through the 6 wrenches ``w[idx]``.

    Returns (ok, value): ok False if the 6 points are affinely dependent or the plane is
    not supporting (wrenches on both sides); value = the origin's signed distance to the
    plane, positive when the origin is on the hull's side.
    """
    d = 6
    mat = np.empty((5, 6))
    for r in range(5):
        for c in range(6):
            mat[r, c] = w[idx[r + 1], c] - w[idx[0], c]
    perm = np.arange(6)
    # Gaussian elimination with full pivoting to row echelon form
    for r in range(5):
        best, br, bc = 0.0, r, r
        for i in range(r, 5):
            for c in range(r, 6):
                v = abs(mat[i, c])
                if v > best:
                    best, br, bc = v, i, c
        if best < 1e-12:
            return False, 0.0
        if br != r:
            for c in range(6):
                tmp = mat[r, c]
                mat[r, c] = mat[br, c]
                mat[br, c] = tmp
        if bc != r:
            for i in range(5):
                tmp = mat[i, r]
                mat[i, r] = mat[i, bc]
                mat[i, bc] = tmp
            tp = perm[r]
            perm[r] = perm[bc]
            perm[bc] = tp
        piv = mat[r, r]
        for i in range(r + 1, 5):
            f = mat[i, r] / piv
            if f != 0.0:
                for c in range(r, 6):
                    mat[i, c] -= f * mat[r, c]
    # null vector: free variable (permuted column 5) = 1, back substitution
    y = np.zeros(6)
    y[5] = 1.0
    for r in range(4, -1, -1):
        acc = mat[r, 5]
        for c in range(r + 1, 5):
            acc += mat[r, c] * y[c]
        y[r] = -acc / mat[r, r]
    a = np.zeros(6)
    for c in range(6):
        a[perm[c]] = y[c]
    na = 0.0
    for c in range(d):
        na += a[c] * a[c]
    na = math.sqrt(na)
    b = 0.0
    for c in range(d):
        a[c] /= na
        b += a[c] * w[idx[0], c]
    lo, hi = 0.0, 0.0
    for i in range(w.shape[0]):
        s = -b
        for c in range(d):
            s += a[c] * w[i, c]
        if s > hi:
            hi = s
        if s < lo:
            lo = s
        if hi > tol and lo < -tol:
            return False, 0.0
    if hi <= tol:
        return True, b          # hull on the side a.x <= b: the origin's distance is b
    return True, -b             # hull on the side a.x >= b: outward normal -a, offset -b


@numba.njit(cache=True)
def _quick_reject(w):
    """A direction u with u . w_i >= 0 for every wrench proves the origin is not interior."""
    n = w.shape[0]
    best = 1.0
    found = False
    for mode in range(3):
        u = np.zeros(6)
        for i in range(n):
            for c in range(6):
                if (mode == 0) or (mode == 1 and c < 3) or (mode == 2 and c >= 3):
                    u[c] += w[i, c] / n
        nu = 0.0
        for c in range(6):
            nu += u[c] * u[c]
        nu = math.sqrt(nu)
        if nu < 1e-12:
            continue
        lo = 1e300
        for i in range(n):
            s = 0.0
            for c in range(6):
                s += u[c] * w[i, c]
            if s < lo:
                lo = s
        if lo >= 0.0:
            found = True
            v = -lo / nu
            if v < best:
                best = v
    return found, best


@numba.njit(cache=True, inline="always")
def _solve3(a, i0, j0, b, i1, j1, c, i2, j2, rhs, x):
    """Cramer's rule for [a[i0,j0] b[i1,j1] c[i2,j2]] x = rhs (columns); False if singular."""
    a0, a1, a2 = a[i0, j0, 0], a[i0, j0, 1], a[i0, j0, 2]
    b0, b1, b2 = b[i1, j1, 0], b[i1, j1, 1], b[i1, j1, 2]
    c0, c1, c2 = c[i2, j2, 0], c[i2, j2, 1], c[i2, j2, 2]
    m0 = b1 * c2 - b2 * c1
    m1 = a1 * c2 - a2 * c1
    m2 = a1 * b2 - a2 * b1
    det = a0 * m0 - b0 * m1 + c0 * m2
    scale = (math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) * math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
             * math.sqrt(c0 * c0 + c1 * c1 + c2 * c2))
    if not abs(det) > 1e-12 * scale:
        return False
    r0, r1, r2 = rhs[0], rhs[1], rhs[2]
    x[0] = (r0 * m0 - b0 * (r1 * c2 - r2 * c1) + c0 * (r1 * b2 - r2 * b1)) / det
    x[1] = (a0 * (r1 * c2 - r2 * c1) - r0 * m1 + c0 * (a1 * r2 - a2 * r1)) / det
    x[2] = (a0 * (b1 * r2 - b2 * r1) - b0 * (a1 * r2 - a2 * r1) + r0 * m2) / det
    return True


@numba.njit(cache=True, inline="always")
def _a_norm(v, rho):
    """|a| of the plane whose traces are ``v``: v_k = alpha + beta x rho_k solved for beta
    from two differences (beta x d = w: beta = d x w / |d|^2 + lam d), then alpha."""
    d1x, d1y, d1z = rho[0, 0] - rho[1, 0], rho[0, 1] - rho[1, 1], rho[0, 2] - rho[1, 2]
    d2x, d2y, d2z = rho[0, 0] - rho[2, 0], rho[0, 1] - rho[2, 1], rho[0, 2] - rho[2, 2]
    w1x, w1y, w1z = v[0, 0] - v[1, 0], v[0, 1] - v[1, 1], v[0, 2] - v[1, 2]
    w2x, w2y, w2z = v[0, 0] - v[2, 0], v[0, 1] - v[2, 1], v[0, 2] - v[2, 2]
    dd = d1x * d1x + d1y * d1y + d1z * d1z
    b0x, b0y, b0z = (d1y * w1z - d1z * w1y) / dd, (d1z * w1x - d1x * w1z) / dd, (d1x * w1y - d1y * w1x) / dd
    nx, ny, nz = d1y * d2z - d1z * d2y, d1z * d2x - d1x * d2z, d1x * d2y - d1y * d2x
    rx = w2x - (b0y * d2z - b0z * d2y)
    ry = w2y - (b0z * d2x - b0x * d2z)
    rz = w2z - (b0x * d2y - b0y * d2x)
    lam = (rx * nx + ry * ny + rz * nz) / (nx * nx + ny * ny + nz * nz)
    bx, by, bz = b0x + lam * d1x, b0y + lam * d1y, b0z + lam * d1z
    ax = v[0, 0] - (by * rho[0, 2] - bz * rho[0, 1])
    ay = v[0, 1] - (bz * rho[0, 0] - bx * rho[0, 2])
    az = v[0, 2] - (bx * rho[0, 1] - by * rho[0, 0])
    return math.sqrt(ax * ax + ay * ay + az * az + bx * bx + by * by + bz * bz)


@numba.njit(cache=True)
def _facet_value(v, forces, rho, tol, witness):
    """Is the plane ``a . w = 1`` a facet? ``v[k] = M_k^T a`` is its trace in contact k's
    force space, so ``a . w_kj - 1 = v_k . f_kj - 1``. Returns (code, value) as
    ``_plane_value``."""
    m, e = forces.shape[0], forces.shape[1]
    vn = 0.0
    for k in range(m):
        vn += abs(v[k, 0]) + abs(v[k, 1]) + abs(v[k, 2])
    t = tol * vn
    k0, j0 = witness[0] // e, witness[0] % e
    k1, j1 = witness[1] // e, witness[1] % e
    s0 = v[k0, 0] * forces[k0, j0, 0] + v[k0, 1] * forces[k0, j0, 1] + v[k0, 2] * forces[k0, j0, 2] - 1.0
    s1 = v[k1, 0] * forces[k1, j1, 0] + v[k1, 1] * forces[k1, j1, 1] + v[k1, 2] * forces[k1, j1, 2] - 1.0
    if (s0 > t and s1 < -t) or (s1 > t and s0 < -t):
        return 0, 0.0
    lo, hi = 0.0, 0.0
    ihi, ilo = 0, 0
    for k in range(m):
        for j in range(e):
            s = v[k, 0] * forces[k, j, 0] + v[k, 1] * forces[k, j, 1] + v[k, 2] * forces[k, j, 2] - 1.0
            if s > hi:
                hi = s
                ihi = k * e + j
            if s < lo:
                lo = s
                ilo = k * e + j
            if hi > t and lo < -t:
                witness[0] = ihi
                witness[1] = ilo
                return 0, 0.0
    na = _a_norm(v, rho)
    if hi <= t:
        return 1, 1.0 / na
    return 1, -1.0 / na


@numba.njit(cache=True)
def _epsilon_nb(w, forces, rho, tol, stop_at_nonpositive):
    """The epsilon metric of 3 contacts from their edge wrenches ``w`` (3E, 6), edge forces
    ``forces`` (3, E, 3) and scaled lever arms ``rho`` (3, 3) = (p - c) / L.

    A plane ``a . w = 1`` (a = (alpha, beta)) is seen by contact k as ``v_k . f = 1`` with
    ``v_k = alpha + beta x rho_k`` (``G a``, G the 9x6 stack of ``M_k^T``); the v's of a
    plane satisfy ``Phi v = 0`` (Phi: the 3x9 left null space of G). A candidate facet puts
    contact k's v on a point (whole polygon), a line (an edge) or a plane (a vertex); with
    ``Phi v = 0`` that is a 3x3 system. (polygon, polygon) planes pass through the origin
    (the two contacts give no torque about the line through them) and take the 6-D path.
    """
    found, v0 = _quick_reject(w)
    if found:
        return v0
    m, e = forces.shape[0], forces.shape[1]
    # Phi's rows: the three pairwise squeezes y_i = rho_j - rho_i, y_j = rho_i - rho_j (no
    # net force, no net torque: sum y_k = 0, sum rho_k x y_k = 0), the left null space of G
    d01 = rho[1] - rho[0]
    d02 = rho[2] - rho[0]
    d12 = rho[2] - rho[1]
    cr = np.array([d01[1] * d02[2] - d01[2] * d02[1], d01[2] * d02[0] - d01[0] * d02[2],
                   d01[0] * d02[1] - d01[1] * d02[0]])
    if math.sqrt(cr @ cr) <= 1e-9 * math.sqrt(d01 @ d01) * math.sqrt(d02 @ d02):
        return 0.0                  # collinear contacts: the wrenches span less than R^6
    # phi[k, r] is the vector row r of Phi applies to contact k's v
    phi = np.zeros((3, 3, 3))
    for c in range(3):
        phi[0, 0, c] = -d01[c]
        phi[1, 0, c] = d01[c]
        phi[0, 1, c] = -d02[c]
        phi[2, 1, c] = d02[c]
        phi[1, 2, c] = -d12[c]
        phi[2, 2, c] = d12[c]
    full = np.array([0, e // 3, (2 * e) // 3])
    # per contact: edges (point + direction), vertices (point + 2 directions), polygon
    # (point), and their images under Phi_k
    ep = np.empty((m, e, 3))
    ez = np.empty((m, e, 3))
    vp = np.empty((m, e, 3))
    vz1 = np.empty((m, e, 3))
    vz2 = np.empty((m, e, 3))
    pp = np.empty((m, 3))
    inlo = np.empty((m, e))
    inhi = np.empty((m, e))
    outlo = np.empty((m, e))
    outhi = np.empty((m, e))
    ea = np.empty((m, e, 3))
    eb = np.empty((m, e, 3))
    va1 = np.empty((m, e, 3))
    va2 = np.empty((m, e, 3))
    vb = np.empty((m, e, 3))
    pb = np.empty((m, 3))
    for k in range(m):
        for j in range(e):
            j1 = (j + 1) % e
            f0x, f0y, f0z = forces[k, j, 0], forces[k, j, 1], forces[k, j, 2]
            f1x, f1y, f1z = forces[k, j1, 0], forces[k, j1, 1], forces[k, j1, 2]
            zx, zy, zz = f0y * f1z - f0z * f1y, f0z * f1x - f0x * f1z, f0x * f1y - f0y * f1x
            g00 = f0x * f0x + f0y * f0y + f0z * f0z
            g01 = f0x * f1x + f0y * f1y + f0z * f1z
            g11 = f1x * f1x + f1y * f1y + f1z * f1z
            dd = g00 * g11 - g01 * g01
            x = (g11 - g01) / dd
            y = (g00 - g01) / dd
            px, py, pz = x * f0x + y * f1x, x * f0y + y * f1y, x * f0z + y * f1z   # on v.f0 = v.f1 = 1
            ez[k, j, 0], ez[k, j, 1], ez[k, j, 2] = zx, zy, zz
            ep[k, j, 0], ep[k, j, 1], ep[k, j, 2] = px, py, pz
            vp[k, j, 0], vp[k, j, 1], vp[k, j, 2] = f0x / g00, f0y / g00, f0z / g00
            # along the edge's line v = p + s z, contact k's other vertices stay on one side
            # of the plane exactly for s in [inlo, inhi] (hull side a.w <= 1) or
            # [outlo, outhi] (a.w >= 1): c_i + s d_i <= 0 resp. >= 0
            lo_in, hi_in, lo_out, hi_out = -np.inf, np.inf, -np.inf, np.inf
            for i in range(e):
                if i == j or i == j1:
                    continue
                fx, fy, fz = forces[k, i, 0], forces[k, i, 1], forces[k, i, 2]
                ci = px * fx + py * fy + pz * fz - 1.0
                di = zx * fx + zy * fy + zz * fz
                if di > 0.0:
                    hi_in = min(hi_in, -ci / di)
                    lo_out = max(lo_out, -ci / di)
                elif di < 0.0:
                    lo_in = max(lo_in, -ci / di)
                    hi_out = min(hi_out, -ci / di)
            inlo[k, j] = lo_in - 1e-9 * (1.0 + abs(lo_in)) if np.isfinite(lo_in) else lo_in
            inhi[k, j] = hi_in + 1e-9 * (1.0 + abs(hi_in)) if np.isfinite(hi_in) else hi_in
            outlo[k, j] = lo_out - 1e-9 * (1.0 + abs(lo_out)) if np.isfinite(lo_out) else lo_out
            outhi[k, j] = hi_out + 1e-9 * (1.0 + abs(hi_out)) if np.isfinite(hi_out) else hi_out
            zn = math.sqrt(zx * zx + zy * zy + zz * zz)
            ux, uy, uz = zx / zn, zy / zn, zz / zn
            sg = math.sqrt(g00)
            vz1[k, j, 0], vz1[k, j, 1], vz1[k, j, 2] = ux, uy, uz
            vz2[k, j, 0] = (f0y * uz - f0z * uy) / sg
            vz2[k, j, 1] = (f0z * ux - f0x * uz) / sg
            vz2[k, j, 2] = (f0x * uy - f0y * ux) / sg
        # the polygon's point: v.f = 1 for three of its vertices, v = sum of the rows' duals
        a0, a1, a2 = forces[k, full[0]], forces[k, full[1]], forces[k, full[2]]
        c12 = np.array([a1[1] * a2[2] - a1[2] * a2[1], a1[2] * a2[0] - a1[0] * a2[2], a1[0] * a2[1] - a1[1] * a2[0]])
        c20 = np.array([a2[1] * a0[2] - a2[2] * a0[1], a2[2] * a0[0] - a2[0] * a0[2], a2[0] * a0[1] - a2[1] * a0[0]])
        c01 = np.array([a0[1] * a1[2] - a0[2] * a1[1], a0[2] * a1[0] - a0[0] * a1[2], a0[0] * a1[1] - a0[1] * a1[0]])
        det = a0[0] * c12[0] + a0[1] * c12[1] + a0[2] * c12[2]
        for c in range(3):
            pp[k, c] = (c12[c] + c20[c] + c01[c]) / det
        for r in range(3):
            b0, b1, b2 = phi[k, r, 0], phi[k, r, 1], phi[k, r, 2]
            for j in range(e):
                ea[k, j, r] = b0 * ez[k, j, 0] + b1 * ez[k, j, 1] + b2 * ez[k, j, 2]
                eb[k, j, r] = b0 * ep[k, j, 0] + b1 * ep[k, j, 1] + b2 * ep[k, j, 2]
                va1[k, j, r] = b0 * vz1[k, j, 0] + b1 * vz1[k, j, 1] + b2 * vz1[k, j, 2]
                va2[k, j, r] = b0 * vz2[k, j, 0] + b1 * vz2[k, j, 1] + b2 * vz2[k, j, 2]
                vb[k, j, r] = b0 * vp[k, j, 0] + b1 * vp[k, j, 1] + b2 * vp[k, j, 2]
            pb[k, r] = b0 * pp[k, 0] + b1 * pp[k, 1] + b2 * pp[k, 2]
    v = np.empty((m, 3))
    rhs = np.empty(3)
    s = np.empty(3)
    idx = np.empty(6, dtype=np.int64)
    witness = np.array([0, w.shape[0] - 1])
    q = 1e300
    any_facet = False
    # (edge, edge, edge)
    for a in range(e):
        for b in range(e):
            for c in range(e):
                for i in range(3):
                    rhs[i] = -(eb[0, a, i] + eb[1, b, i] + eb[2, c, i])
                ok = _solve3(ea, 0, a, ea, 1, b, ea, 2, c, rhs, s)
                if ok:
                    inner = (inlo[0, a] <= s[0] <= inhi[0, a] and inlo[1, b] <= s[1] <= inhi[1, b]
                             and inlo[2, c] <= s[2] <= inhi[2, c])
                    outer = (outlo[0, a] <= s[0] <= outhi[0, a] and outlo[1, b] <= s[1] <= outhi[1, b]
                             and outlo[2, c] <= s[2] <= outhi[2, c])
                    if not (inner or outer):
                        continue
                    for i in range(3):
                        v[0, i] = ep[0, a, i] + s[0] * ez[0, a, i]
                        v[1, i] = ep[1, b, i] + s[1] * ez[1, b, i]
                        v[2, i] = ep[2, c, i] + s[2] * ez[2, c, i]
                    code, val = _facet_value(v, forces, rho, tol, witness)
                else:
                    idx[0], idx[1] = a, (a + 1) % e
                    idx[2], idx[3] = e + b, e + (b + 1) % e
                    idx[4], idx[5] = 2 * e + c, 2 * e + (c + 1) % e
                    okp, val = _plane_value(w, idx, tol)
                    code = 1 if okp else 0
                if code == 1:
                    any_facet = True
                    if val < q:
                        q = val
                        if stop_at_nonpositive and q <= tol:
                            return q
    # (polygon, edge, vertex) in every order
    for kp in range(3):
        for ke in range(3):
            if ke == kp:
                continue
            kv = 3 - kp - ke
            for b in range(e):
                for c in range(e):
                    for i in range(3):
                        rhs[i] = -(pb[kp, i] + eb[ke, b, i] + vb[kv, c, i])
                    ok = _solve3(ea, ke, b, va1, kv, c, va2, kv, c, rhs, s)
                    if ok:
                        if not (inlo[ke, b] <= s[0] <= inhi[ke, b] or outlo[ke, b] <= s[0] <= outhi[ke, b]):
                            continue
                        for i in range(3):
                            v[kp, i] = pp[kp, i]
                            v[ke, i] = ep[ke, b, i] + s[0] * ez[ke, b, i]
                            v[kv, i] = vp[kv, c, i] + s[1] * vz1[kv, c, i] + s[2] * vz2[kv, c, i]
                        code, val = _facet_value(v, forces, rho, tol, witness)
                    else:
                        for t in range(3):
                            idx[t] = kp * e + full[t]
                        idx[3], idx[4] = ke * e + b, ke * e + (b + 1) % e
                        idx[5] = kv * e + c
                        okp, val = _plane_value(w, idx, tol)
                        code = 1 if okp else 0
                    if code == 1:
                        any_facet = True
                        if val < q:
                            q = val
                            if stop_at_nonpositive and q <= tol:
                                return q
    # (polygon, polygon, -): planes through the origin
    for k1 in range(3):
        for k2 in range(k1 + 1, 3):
            for t in range(3):
                idx[t] = k1 * e + full[t]
                idx[3 + t] = k2 * e + full[t]
            okp, val = _plane_value(w, idx, tol)
            if okp:
                any_facet = True
                if val < q:
                    q = val
                    if stop_at_nonpositive and q <= tol:
                        return q
    if not any_facet:
        return 0.0
    return q


def _centre_length(p: np.ndarray, centre: np.ndarray | None, length: float | None) -> tuple[np.ndarray, float]:
    c = p.mean(axis=0) if centre is None else np.asarray(centre, dtype=float).reshape(3)
    if length is None:
        length = float(np.max(np.linalg.norm(p - c, axis=1))) or 1.0
    if not length > 0.0:
        raise QualityInputError(f"the torque scaling length must be > 0 m (got {length})")
    return c, float(length)


def contact_wrenches(points: np.ndarray, normals: np.ndarray, *, mu: float = DEFAULT_MU,
                     n_edges: int = DEFAULT_EDGES, centre: np.ndarray | None = None,
                     length: float | None = None) -> np.ndarray:
    """(m * n_edges, 6) friction-cone edge wrenches of m contacts (outward ``normals``)."""
    p, n = _check(points, normals)
    c, ln = _centre_length(p, centre, length)
    return _wrenches_nb(p, n, float(mu), int(n_edges), c, ln)


def epsilon_qhull(points: np.ndarray, normals: np.ndarray, *, mu: float = DEFAULT_MU,
                  n_edges: int = DEFAULT_EDGES, centre: np.ndarray | None = None,
                  length: float | None = None) -> float:
    """The reference Q: qhull's hull of the wrenches, ``min over facets of -offset``."""
    w = contact_wrenches(points, normals, mu=mu, n_edges=n_edges, centre=centre, length=length)
    try:
        hull = ConvexHull(w)
    except QhullError:
        return 0.0
    q = float(np.min(-hull.equations[:, -1]))
    return 0.0 if abs(q) <= ZERO_TOL else q


def epsilon_quality(points: np.ndarray, normals: np.ndarray, *, mu: float = DEFAULT_MU,
                    n_edges: int = DEFAULT_EDGES, centre: np.ndarray | None = None,
                    length: float | None = None) -> float:
    """The fast exact Q of three contacts (``points``, outward ``normals``: (3, 3) each)."""
    p, n = _check(points, normals)
    if p.shape[0] != 3:
        raise QualityInputError(f"the fast epsilon metric takes 3 contacts (thumb + 2 fingers); got {p.shape[0]}"
                                " (use epsilon_qhull for other counts)")
    if int(n_edges) < 3:
        raise QualityInputError(f"n_edges must be >= 3 (got {n_edges})")
    c, ln = _centre_length(p, centre, length)
    return fast_epsilon(p, n, float(mu), int(n_edges), c, ln)


def fast_epsilon(p: np.ndarray, n: np.ndarray, mu: float, n_edges: int, centre: np.ndarray, length: float) -> float:
    """``epsilon_quality`` without the input checks (the planner's inner loop)."""
    w = _wrenches_nb(p, n, mu, n_edges, centre, length)
    forces = np.ascontiguousarray(w[:, :3]).reshape(3, n_edges, 3)
    rho = (p - centre) / length
    q = float(_epsilon_nb(w, forces, rho, 1e-10, True))
    return 0.0 if abs(q) <= ZERO_TOL else q
