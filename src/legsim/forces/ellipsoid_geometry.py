r"""Contact geometry of ellipsoids against planes and against each other (no force laws).

Numba kernels on plain float64 arrays in the world frame. An ellipsoid is its centre ``c``
(3,), a rotation ``R`` (3, 3) whose columns are its axes in world, and semi-axes ``a`` (3,).
Lengths in metres (any consistent unit works). Both contact types return the penetration
``delta``: positive when overlapping, negative when apart (then ``-delta`` is the gap)::

        ellipsoid 1            ellipsoid 2              ellipsoid
         .-----.                .-----.                  .---.
        /       \   n -->      /       \                /  c  \      free side
       |    c1   P1 ------- P2   c2     |               \     /        ^ n
        \       /  gap=-delta  \       /                 '-x-'  x = deepest point
         '-----'                '-----'          ----------+---------- plane
                                                   delta = h(n) - d,  d = n.(c - p0)

Ellipsoid-ellipsoid (minimum-translation / support-function form): for convex bodies the
signed distance is the maximum over unit n of the gap g(n) = n.(c2 - c1) - h1(n) - h2(n),
with h_i(n) = |diag(a_i) R_i^T n| the support function about the centre (h_i(-n) = h_i(n)).
grad g = P2 - P1, with P1 = support_1(n) (outward normal n) and P2 = support_2(-n) (outward
normal -n), so a stationary point on the unit sphere has P2 - P1 parallel to n: exactly the
common-normal condition. Separated, the maximum is unique and is the Euclidean distance
(separating-axis theorem); overlapping, it is minus the penetration depth (minimum translation
distance), and deep overlaps have further local maxima, so the warm start keeps the branch of
the previous step. Solver: Newton on the sphere's tangent plane (2 unknowns, Riemannian
Hessian) with a negative-definite safeguard, an escape from minima, a step cap and backtracking.
"""

import math

import numba

from legsim.forces.compile_options import HELPER, KERNEL

_MAX_STEP = 0.5        # largest tangent-plane step (rad): a poor start cannot jump branches
_MAX_HALVINGS = 8      # backtracking halvings before a step is taken as it stands
_TRUSTED_STEP = 1e-3   # Newton steps below this (rad), Hessian negative definite: no ascent test


@numba.njit(forceinline=True, **HELPER)
def _to_local(R, x0, x1, x2):
    # R^T x: world vector into the ellipsoid frame.
    return (R[0, 0] * x0 + R[1, 0] * x1 + R[2, 0] * x2,
            R[0, 1] * x0 + R[1, 1] * x1 + R[2, 1] * x2,
            R[0, 2] * x0 + R[1, 2] * x1 + R[2, 2] * x2)


@numba.njit(**KERNEL)
def support_function(R, a, n):
    """Support function of an ellipsoid about its centre, h(n) = |diag(a) R^T n|.

    Parameters
    ----------
    R, a : ndarray, shapes (3, 3) and (3,)
        Rotation (columns = ellipsoid axes in world) and semi-axes (m, all positive).
    n : ndarray, shape (3,)
        Direction (unit vector, world).

    Returns
    -------
    float
        max over surface points x of n.(x - c) (m); equal for n and -n.
    """
    u0, u1, u2 = _to_local(R, n[0], n[1], n[2])
    return math.sqrt((a[0] * u0) ** 2 + (a[1] * u1) ** 2 + (a[2] * u2) ** 2)


@numba.njit(forceinline=True, **HELPER)
def _support(c, R, a, n0, n1, n2):
    # h(n) and the support point for direction n (scalars: one compile for every caller).
    u0, u1, u2 = _to_local(R, n0, n1, n2)
    w0, w1, w2 = a[0] ** 2 * u0, a[1] ** 2 * u1, a[2] ** 2 * u2
    h = math.sqrt(u0 * w0 + u1 * w1 + u2 * w2)
    inv_h = 1.0 / h
    return (h, c[0] + (R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2) * inv_h,
            c[1] + (R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2) * inv_h,
            c[2] + (R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2) * inv_h)


@numba.njit(**KERNEL)
def support_point(c, R, a, n, out):
    """Surface point whose outward normal is n: x = c + R diag(a)^2 R^T n / h(n).

    Parameters
    ----------
    c, R, a : ndarray
        Centre (m, world), rotation (columns = axes in world), semi-axes (m).
    n : ndarray, shape (3,)
        Outward normal wanted at the point (unit vector, world).
    out : ndarray, shape (3,)
        Receives the support point (m, world).

    Returns
    -------
    float
        The support function h(n) (m).
    """
    h, out[0], out[1], out[2] = _support(c, R, a, n[0], n[1], n[2])
    return h


@numba.njit(**KERNEL)
def ellipsoid_plane_penetration(c, R, a, plane_point, plane_normal, deepest_out):
    """Penetration of an ellipsoid into a plane (half-space), exact in closed form.

    Parameters
    ----------
    c, R, a : ndarray
        Ellipsoid centre (m, world), rotation (columns = axes in world), semi-axes (m).
    plane_point : ndarray, shape (3,)
        Any point of the plane (m, world).
    plane_normal : ndarray, shape (3,)
        Unit normal pointing to the free side, toward the ellipsoid.
    deepest_out : ndarray, shape (3,)
        Receives the deepest point of the ellipsoid, the support point in direction -n,
        c - R diag(a)^2 R^T n / h (m, world). It is defined whether or not there is contact.

    Returns
    -------
    float
        delta = h(n) - n.(c - plane_point) (m): positive = penetration depth, negative = the
        exact distance between the ellipsoid and the plane.
    """
    d = (plane_normal[0] * (c[0] - plane_point[0]) + plane_normal[1] * (c[1] - plane_point[1])
         + plane_normal[2] * (c[2] - plane_point[2]))
    h, deepest_out[0], deepest_out[1], deepest_out[2] = _support(
        c, R, a, -plane_normal[0], -plane_normal[1], -plane_normal[2])
    return h - d


@numba.njit(forceinline=True, **HELPER)
def _tangent_basis(n0, n1, n2):
    # Orthonormal t1, t2 with n; the helper axis is the world axis least aligned with n.
    if abs(n0) <= abs(n1) and abs(n0) <= abs(n2):
        x0, x1, x2 = 0.0, -n2, n1          # n x e_x
    elif abs(n1) <= abs(n2):
        x0, x1, x2 = n2, 0.0, -n0          # n x e_y
    else:
        x0, x1, x2 = -n1, n0, 0.0          # n x e_z
    s = 1.0 / math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 * s, x1 * s, x2 * s
    return x0, x1, x2, n1 * x2 - n2 * x1, n2 * x0 - n0 * x2, n0 * x1 - n1 * x0


@numba.njit(forceinline=True, **HELPER)
def _body_terms(R, a, n0, n1, n2, t10, t11, t12, t20, t21, t22):
    # h(n), tangential components t_k.grad h, and tangent-plane Hessian K_kl of h at n.
    u0, u1, u2 = _to_local(R, n0, n1, n2)
    p0, p1, p2 = _to_local(R, t10, t11, t12)
    q0, q1, q2 = _to_local(R, t20, t21, t22)
    s0, s1, s2 = a[0] ** 2, a[1] ** 2, a[2] ** 2
    h = math.sqrt(s0 * u0 * u0 + s1 * u1 * u1 + s2 * u2 * u2)
    inv_h = 1.0 / h
    gp = (s0 * p0 * u0 + s1 * p1 * u1 + s2 * p2 * u2) * inv_h
    gq = (s0 * q0 * u0 + s1 * q1 * u1 + s2 * q2 * u2) * inv_h
    # grad^2 h = (R A^2 R^T - h^2 grad h grad h^T) / h  (Hessian of a norm |M n|)
    kpp = (s0 * p0 * p0 + s1 * p1 * p1 + s2 * p2 * p2 - gp * gp) * inv_h
    kpq = (s0 * p0 * q0 + s1 * p1 * q1 + s2 * p2 * q2 - gp * gq) * inv_h
    kqq = (s0 * q0 * q0 + s1 * q1 * q1 + s2 * q2 * q2 - gq * gq) * inv_h
    return h, gp, gq, kpp, kpq, kqq


@numba.njit(forceinline=True, **HELPER)
def _gap(R1, a1, R2, a2, d0, d1, d2, n0, n1, n2):
    # g(n) = n.(c2 - c1) - h1(n) - h2(n): signed gap of the two bodies along n.
    u0, u1, u2 = _to_local(R1, n0, n1, n2)
    v0, v1, v2 = _to_local(R2, n0, n1, n2)
    h1 = math.sqrt((a1[0] * u0) ** 2 + (a1[1] * u1) ** 2 + (a1[2] * u2) ** 2)
    h2 = math.sqrt((a2[0] * v0) ** 2 + (a2[1] * v1) ** 2 + (a2[2] * v2) ** 2)
    return n0 * d0 + n1 * d1 + n2 * d2 - h1 - h2


@numba.njit(**KERNEL)
def ellipsoid_ellipsoid_common_normal(c1, R1, a1, c2, R2, a2, guess, out, max_iter, angle_tol):
    """Common normal of two ellipsoids by Newton ascent of the support-function gap.

    Parameters
    ----------
    c1, R1, a1, c2, R2, a2 : ndarray
        Ellipsoids 1 and 2: centre (m, world), rotation (columns = axes in world), semi-axes (m).
    guess : ndarray, shape (3,)
        Warm start for the normal from body 1 to body 2 (world; need not be unit). If its
        norm is zero, c2 - c1 is used, and if that is zero too, +z.
    out : ndarray, shape (9,)
        Receives [normal (3, unit, from body 1 to body 2), point on ellipsoid 1 (3),
        point on ellipsoid 2 (3)], world frame, metres. The outward surface normal is +normal
        at the first point and -normal at the second; point2 - point1 = -delta * normal.
    max_iter : int
        Cap on Newton iterations (20 is ample; a warm start needs 1 to 3).
    angle_tol : float
        The precision of the normal (rad), e.g. 1e-10: stop when a step on the tangent plane is
        below it, or when a trusted Newton step (small, the Hessian negative definite) is below
        ``0.1 sqrt(angle_tol)``, which leaves an error of the order of its square.

    Returns
    -------
    delta : float
        Penetration along the common normal (m): positive when overlapping (the minimum
        translation distance on the branch of the warm start), negative when separated
        (then -delta is the Euclidean distance).
    n_iter : int
        Newton iterations used.
    converged : bool
        True when the last step met ``angle_tol`` as above.
    """
    d0, d1, d2 = c2[0] - c1[0], c2[1] - c1[1], c2[2] - c1[2]
    n0, n1, n2 = guess[0], guess[1], guess[2]
    norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if norm == 0.0:
        n0, n1, n2 = d0, d1, d2
        norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if norm == 0.0:
            n0, n1, n2, norm = 0.0, 0.0, 1.0, 1.0
    n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
    # Size of the problem (m): sets the round-off allowance in the ascent test.
    scale = max(a1[0], a1[1], a1[2]) + max(a2[0], a2[1], a2[2])
    converged, n_iter = False, 0
    settled = 0.1 * math.sqrt(angle_tol)
    for it in range(max_iter):
        n_iter = it + 1
        t10, t11, t12, t20, t21, t22 = _tangent_basis(n0, n1, n2)
        h1, gp1, gq1, kpp1, kpq1, kqq1 = _body_terms(R1, a1, n0, n1, n2,
                                                     t10, t11, t12, t20, t21, t22)
        h2, gp2, gq2, kpp2, kpq2, kqq2 = _body_terms(R2, a2, n0, n1, n2,
                                                     t10, t11, t12, t20, t21, t22)
        g = n0 * d0 + n1 * d1 + n2 * d2 - h1 - h2
        # Tangential part of grad g = P2 - P1; zero exactly at a common normal.
        gp = t10 * d0 + t11 * d1 + t12 * d2 - gp1 - gp2
        gq = t20 * d0 + t21 * d1 + t22 * d2 - gq1 - gq2
        # Riemannian Hessian on the sphere: P grad^2 g P - (n.grad g) I, and n.grad g = g.
        hpp = -kpp1 - kpp2 - g
        hpq = -kpq1 - kpq2
        hqq = -kqq1 - kqq2 - g
        mean = 0.5 * (hpp + hqq)
        lam_max = mean + math.sqrt((0.5 * (hpp - hqq)) ** 2 + hpq * hpq)
        floor = 1e-3 * scale
        shifted = lam_max > -floor
        shift = 0.0
        if shifted:
            # Not a maximum here (deep overlap branch): shift to a negative-definite model.
            shift = lam_max + floor + abs(mean)
            hpp -= shift
            hqq -= shift
        det = hpp * hqq - hpq * hpq
        inv_det = 1.0 / det
        sp = (hpq * gq - hqq * gp) * inv_det
        sq = (hpq * gp - hpp * gq) * inv_det
        step = math.sqrt(sp * sp + sq * sq)
        if lam_max > floor and step < _TRUSTED_STEP:
            # Near a minimum or saddle of g: leave along the direction of largest curvature.
            vp, vq = hpq, lam_max - (hpp + shift)  # eigenvector of the unshifted Hessian
            wp, wq = lam_max - (hqq + shift), hpq
            if wp * wp + wq * wq > vp * vp + vq * vq:
                vp, vq = wp, wq
            norm_v = math.sqrt(vp * vp + vq * vq)
            if norm_v == 0.0:
                vp, vq, norm_v = 1.0, 0.0, 1.0
            sign = -1.0 if vp * gp + vq * gq < 0.0 else 1.0
            sp, sq, step = sign * vp / norm_v, sign * vq / norm_v, 1.0
        if step > _MAX_STEP:
            sp, sq, step = sp * _MAX_STEP / step, sq * _MAX_STEP / step, _MAX_STEP
        trusted = step < _TRUSTED_STEP and not shifted
        for _ in range(_MAX_HALVINGS):
            m0 = n0 + sp * t10 + sq * t20
            m1 = n1 + sp * t11 + sq * t21
            m2 = n2 + sp * t12 + sq * t22
            inv = 1.0 / math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
            m0, m1, m2 = m0 * inv, m1 * inv, m2 * inv
            # A small pure Newton step is trusted (quadratic model); others must ascend.
            if trusted:
                break
            if _gap(R1, a1, R2, a2, d0, d1, d2, m0, m1, m2) >= g - 1e-14 * scale:
                break
            sp, sq, step = 0.5 * sp, 0.5 * sq, 0.5 * step
        n0, n1, n2 = m0, m1, m2
        # a trusted Newton step leaves an error of the order of its square (quadratic
        # convergence): one of sqrt(angle_tol) / 10 leaves about angle_tol / 100
        if step < angle_tol or trusted and step < settled:
            converged = True
            break
    out[0], out[1], out[2] = n0, n1, n2
    h1, out[3], out[4], out[5] = _support(c1, R1, a1, n0, n1, n2)
    h2, out[6], out[7], out[8] = _support(c2, R2, a2, -n0, -n1, -n2)
    delta = h1 + h2 - (n0 * d0 + n1 * d1 + n2 * d2)
    return delta, n_iter, converged


@numba.njit(**KERNEL)
def ellipsoid_ellipsoid_penetration(c1, R1, a1, c2, R2, a2, guess, out):
    """Penetration of two ellipsoids along their common normal (20 iterations, 1e-10 rad).

    Parameters
    ----------
    c1, R1, a1, c2, R2, a2, guess, out : ndarray
        As in `ellipsoid_ellipsoid_common_normal`; pass the previous step's ``out[0:3]`` as
        ``guess`` (a zero vector means c2 - c1).

    Returns
    -------
    float
        delta (m): positive = penetration depth, negative = separation distance.

    See Also
    --------
    ellipsoid_ellipsoid_common_normal : same solver, with iteration count and convergence flag.
    """
    delta, _, _ = ellipsoid_ellipsoid_common_normal(c1, R1, a1, c2, R2, a2, guess, out,
                                                    20, 1e-10)
    return delta
