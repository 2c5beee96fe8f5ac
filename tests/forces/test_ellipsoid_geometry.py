"""Ellipsoid contact geometry against closed forms, brute-force sampling and MuJoCo.

Oracles
-------
* Plane: the closed form is the exact minimum of n.(x - p0) over the surface, so no surface
  sample may lie below it, and a dense sample must come within the sampling error above it.
* Ellipsoid pair, brute force (valid separated *and* overlapping): the signed distance of two
  convex bodies is max over unit n of [min_{y in S2} n.y - max_{x in S1} n.x]. It is evaluated
  with the surfaces replaced by dense point samples (no support-function formula is used),
  maximised over a global set of directions and then refined locally. Sampling each surface
  with N points on the unit sphere (Fibonacci lattice, x = c + R diag(a) u) under-estimates
  each support value h by h * (1 - cos theta), theta the lattice's covering radius; measured
  1 - cos theta <= 3.4 / N, so the bound used is 4 h / N.
* Ellipsoid pair, MuJoCo: ``mujoco.mj_geomDistance`` (GJK distance when separated, EPA
  penetration depth when overlapping; negative when penetrating).
"""

import mujoco
import numpy as np
import pytest
from contact_reference import fibonacci_sphere
from scipy.spatial.transform import Rotation

from legsim.forces.ellipsoid_geometry import (
    ellipsoid_ellipsoid_common_normal,
    ellipsoid_ellipsoid_penetration,
    ellipsoid_plane_penetration,
    support_function,
    support_point,
)

N_POSES = 200
# Brute-force tolerance asked for: 1 % of the smallest semi-axis (sampling error ~0.3 %).
BRUTE_REL_TOL = 0.01
# MuJoCo GJK/EPA run to ccd_tolerance = 1e-6; 1e-5 m is the agreement asked for.
MUJOCO_TOL = 1e-5


SURFACE_SAMPLES = fibonacci_sphere(4000)
COARSE_DIRECTIONS = fibonacci_sphere(600)


def surface_points(c, R, a, unit=SURFACE_SAMPLES):
    return c + (unit * a) @ R.T


def brute_signed_distance(c1, R1, a1, c2, R2, a2):
    """Signed distance (m, negative = overlap) and its direction, from surface samples only."""
    x, y = surface_points(c1, R1, a1), surface_points(c2, R2, a2)

    def gaps(directions):
        return (y @ directions.T).min(axis=0) - (x @ directions.T).max(axis=0)

    g = gaps(COARSE_DIRECTIONS)
    n = COARSE_DIRECTIONS[np.argmax(g)]
    radius, grid = 0.15, np.linspace(-1.0, 1.0, 9)
    for _ in range(10):
        t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        s, t = np.meshgrid(radius * grid, radius * grid)
        cand = n + s.reshape(-1, 1) * t1 + t.reshape(-1, 1) * t2
        cand /= np.linalg.norm(cand, axis=1)[:, None]
        g = gaps(cand)
        n = cand[np.argmax(g)]
        radius *= 0.4
    return g.max(), n


def random_pair(rng, penetration_fraction):
    """Two random ellipsoids; along a random direction their gap is -fraction * min semi-axis."""
    a1, a2 = rng.uniform(0.01, 0.04, 3), rng.uniform(0.01, 0.04, 3)
    R1 = Rotation.random(random_state=rng).as_matrix()
    R2 = Rotation.random(random_state=rng).as_matrix()
    c1 = rng.normal(size=3) * 0.05
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    reach = support_function(R1, a1, n) + support_function(R2, a2, n)
    c2 = c1 + n * (reach - penetration_fraction * min(a1.min(), a2.min()))
    return c1, R1, a1, c2, R2, a2


def mixed_poses():
    rng = np.random.default_rng(20240611)
    # Half separated by up to 1.5, half overlapping by up to 0.3 smallest semi-axes along the
    # drawn direction (the overlap along the common normal is smaller, so some separate).
    fractions = np.concatenate([rng.uniform(-1.5, 0.0, N_POSES // 2),
                                rng.uniform(0.0, 0.3, N_POSES - N_POSES // 2)])
    return [random_pair(rng, f) for f in rng.permutation(fractions)]


class MujocoPair:
    """Two world-fixed ellipsoid geoms whose size and pose are overwritten per query."""

    def __init__(self):
        xml = """<mujoco><worldbody>
          <geom type="ellipsoid" size="0.01 0.02 0.03" contype="0" conaffinity="0"/>
          <geom type="ellipsoid" size="0.01 0.02 0.03" contype="0" conaffinity="0"/>
        </worldbody></mujoco>"""
        self.model = mujoco.MjModel.from_xml_string(xml)
        # The compiler marks these geoms as sharing the body frame, which would make
        # mj_kinematics ignore geom_pos/geom_quat written below.
        self.model.geom_sameframe[:] = 0
        self.data = mujoco.MjData(self.model)

    def distance(self, c1, R1, a1, c2, R2, a2, distmax=1.0):
        m = self.model
        for g, (c, R, a) in enumerate([(c1, R1, a1), (c2, R2, a2)]):
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, R.flatten())
            m.geom_size[g], m.geom_pos[g], m.geom_quat[g] = a, c, quat
            m.geom_rbound[g] = a.max()
            m.geom_aabb[g] = np.concatenate([np.zeros(3), a])
        mujoco.mj_kinematics(m, self.data)
        fromto = np.zeros(6)
        dist = mujoco.mj_geomDistance(m, self.data, 0, 1, distmax, fromto)
        return dist, fromto


@pytest.fixture(scope="module")
def solved_poses():
    """(pose, delta, out, n_iter, converged) for every mixed pose, cold-started from c2 - c1."""
    results = []
    for pose in mixed_poses():
        out = np.zeros(9)
        delta, n_iter, converged = ellipsoid_ellipsoid_common_normal(
            *pose, np.zeros(3), out, 20, 1e-10)
        results.append((pose, delta, out, n_iter, converged))
    return results


# ---------------------------------------------------------------- ellipsoid vs plane


def test_plane_sphere_is_exact():
    rng = np.random.default_rng(1)
    deepest = np.zeros(3)
    for _ in range(50):
        r = rng.uniform(0.005, 0.05)
        R = Rotation.random(random_state=rng).as_matrix()
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        p0, height = rng.normal(size=3), rng.uniform(-0.5, 1.5) * r
        c = p0 + height * n + np.cross(n, rng.normal(size=3))  # any in-plane offset
        delta = ellipsoid_plane_penetration(c, R, np.full(3, r), p0, n, deepest)
        assert delta == pytest.approx(r - height, abs=1e-15)
        np.testing.assert_allclose(deepest, c - r * n, atol=1e-15)


def test_plane_tilted_ellipsoid_matches_dense_sampling():
    rng = np.random.default_rng(2)
    dense = fibonacci_sphere(20000)
    sampling_error = 4.0 / len(dense)  # relative under-estimate of h (module docstring)
    deepest = np.zeros(3)
    for _ in range(30):
        a = rng.uniform(0.005, 0.05, 3)
        R = Rotation.random(random_state=rng).as_matrix()
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        p0 = rng.normal(size=3) * 0.1
        c = p0 + n * rng.uniform(-0.3, 1.2) * a.max()
        delta = ellipsoid_plane_penetration(c, R, a, p0, n, deepest)
        heights = (surface_points(c, R, a, dense) - p0) @ n
        h = support_function(R, a, n)
        # Closed form is the true minimum: no sample deeper, densest samples nearly as deep.
        assert heights.min() >= -delta - 1e-15
        assert heights.min() <= -delta + sampling_error * h
        # Deepest point: on the surface, at height -delta, outward normal = -n.
        local = R.T @ (deepest - c)
        assert np.sum((local / a) ** 2) == pytest.approx(1.0, abs=1e-12)
        assert (deepest - p0) @ n == pytest.approx(-delta, abs=1e-15)
        outward = R @ (local / a ** 2)
        np.testing.assert_allclose(outward / np.linalg.norm(outward), -n, atol=1e-12)


def test_support_point_has_requested_normal():
    rng = np.random.default_rng(3)
    point = np.zeros(3)
    for _ in range(20):
        a, c = rng.uniform(0.005, 0.05, 3), rng.normal(size=3)
        R = Rotation.random(random_state=rng).as_matrix()
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        h = support_point(c, R, a, n, point)
        local = R.T @ (point - c)
        outward = R @ (local / a ** 2)
        assert np.sum((local / a) ** 2) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(outward / np.linalg.norm(outward), n, atol=1e-12)
        assert (point - c) @ n == pytest.approx(h, rel=1e-14)


# ---------------------------------------------------------------- ellipsoid vs ellipsoid


def test_spheres_closed_form_both_signs():
    rng = np.random.default_rng(4)
    out = np.zeros(9)
    for gap in (0.01, 1e-4, 0.0, -1e-3, -0.008):
        r1, r2 = 0.02, 0.015
        c1, e = rng.normal(size=3), rng.normal(size=3)
        e /= np.linalg.norm(e)
        c2 = c1 + (r1 + r2 + gap) * e
        R1 = Rotation.random(random_state=rng).as_matrix()
        R2 = Rotation.random(random_state=rng).as_matrix()
        delta = ellipsoid_ellipsoid_penetration(
            c1, R1, np.full(3, r1), c2, R2, np.full(3, r2), np.zeros(3), out)
        for guess in (np.zeros(3), -e):  # from the centre line and from its antipode
            delta = ellipsoid_ellipsoid_penetration(
                c1, R1, np.full(3, r1), c2, R2, np.full(3, r2), guess, out)
            assert delta == pytest.approx(-gap, abs=1e-15)
            np.testing.assert_allclose(out[0:3], e, atol=1e-12)
            np.testing.assert_allclose(out[3:6], c1 + r1 * e, atol=1e-15)
            np.testing.assert_allclose(out[6:9], c2 - r2 * e, atol=1e-15)


@pytest.mark.slow  # 45 s in a full run on the shared 2-core machine
def test_signed_distance_matches_brute_force(solved_poses):
    worst = 0.0
    for pose, delta, _, _, converged in solved_poses:
        assert converged
        brute, _ = brute_signed_distance(*pose)
        smallest = min(pose[2].min(), pose[5].min())
        err = abs(-delta - brute) / smallest
        worst = max(worst, err)
        assert err < BRUTE_REL_TOL
    n_overlap = sum(d > 0 for _, d, _, _, _ in solved_poses)
    print(f"\nbrute force: worst |error| = {100 * worst:.3f} % of smallest semi-axis "
          f"({n_overlap} overlapping, {N_POSES - n_overlap} separated)")


def test_deeper_overlap_still_matches_brute_force():
    # Beyond the asked range: up to 0.5 smallest semi-axes along the drawn direction.
    rng = np.random.default_rng(6)
    out = np.zeros(9)
    for fraction in rng.uniform(0.3, 0.5, 40):
        pose = random_pair(rng, fraction)
        delta, _, converged = ellipsoid_ellipsoid_common_normal(
            *pose, np.zeros(3), out, 20, 1e-10)
        brute, _ = brute_signed_distance(*pose)
        assert converged
        assert abs(-delta - brute) < BRUTE_REL_TOL * min(pose[2].min(), pose[5].min())


def test_worst_start_reaches_a_common_normal():
    # Guess = -(c2 - c1), the minimum of g for spheres: the solver must leave it. Overlaps up
    # to 1.5 smallest semi-axes, where several common normals exist: any converged one is a
    # local maximum of g, so its penetration is never below the global minimum translation.
    rng = np.random.default_rng(7)
    out = np.zeros(9)
    for fraction in rng.uniform(-1.0, 1.5, 40):
        pose = random_pair(rng, fraction)
        delta, _, converged = ellipsoid_ellipsoid_common_normal(
            *pose, pose[0] - pose[3], out, 20, 1e-10)
        brute, _ = brute_signed_distance(*pose)
        tol = BRUTE_REL_TOL * min(pose[2].min(), pose[5].min())
        assert converged
        assert delta > -brute - tol
        if delta < 0.0:  # separated: the common normal is unique
            assert abs(-delta - brute) < tol
        np.testing.assert_allclose(out[6:9] - out[3:6], -delta * out[0:3], atol=1e-12)


def test_a_warm_start_settles_in_two_or_three_steps_at_the_precision_asked(solved_poses):
    """From the previous step's normal, a few Newton steps reach the common normal to the
    requested precision: a trusted step below 0.1 sqrt(angle_tol) ends the solve (it leaves an
    error of the order of its square), one iteration sooner than a step below angle_tol."""
    warm = np.zeros(9)
    for pose, delta, out, _, converged in solved_poses:
        if not converged or delta > 0.0:  # separated: one common normal, the one to find
            continue
        exact = np.zeros(9)  # to round-off: every one of 30 iterations taken
        ellipsoid_ellipsoid_common_normal(*pose, out[0:3], exact, 30, 0.0)
        for offset in (1e-6, 1e-4):
            tilt = np.cross(exact[0:3], [0.3, -0.5, 0.8])
            guess = exact[0:3] + offset * tilt / np.linalg.norm(tilt)
            _, n_iter, ok = ellipsoid_ellipsoid_common_normal(*pose, guess, warm, 20, 1e-12)
            assert ok and n_iter <= (2 if offset < 1e-5 else 3)
            assert np.linalg.norm(np.cross(warm[0:3], exact[0:3])) < 1e-12
            np.testing.assert_allclose(warm[3:9], exact[3:9], rtol=0.0, atol=1e-14)


def test_matches_mujoco_geom_distance(solved_poses):
    pair = MujocoPair()
    worst_separated, worst_overlap, worst_points = 0.0, 0.0, 0.0
    for pose, delta, out, _, _ in solved_poses:
        dist, fromto = pair.distance(*pose)
        if delta < 0.0:
            worst_separated = max(worst_separated, abs(-delta - dist))
            # Nearest points are unique for separated convex bodies.
            worst_points = max(worst_points, np.abs(fromto - out[3:9]).max())
        else:
            worst_overlap = max(worst_overlap, abs(-delta - dist))
    print(f"\nmj_geomDistance: separated worst {worst_separated:.2e} m, nearest points "
          f"{worst_points:.2e} m; overlapping worst {worst_overlap:.2e} m")
    assert worst_separated < MUJOCO_TOL
    assert worst_points < 10 * MUJOCO_TOL  # points are first order in the GJK error
    assert worst_overlap < MUJOCO_TOL


def test_points_on_surfaces_and_normals_common(solved_poses):
    for pose, delta, out, _, _ in solved_poses:
        c1, R1, a1, c2, R2, a2 = pose
        n, p1, p2 = out[0:3], out[3:6], out[6:9]
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-14)
        for c, R, a, p, sense in ((c1, R1, a1, p1, 1.0), (c2, R2, a2, p2, -1.0)):
            local = R.T @ (p - c)
            assert abs(np.sum((local / a) ** 2) - 1.0) < 1e-9
            outward = R @ (local / a ** 2)
            np.testing.assert_allclose(outward / np.linalg.norm(outward), sense * n, atol=1e-9)
        # Common-normal condition: P2 - P1 lies along n, with length -delta.
        gap_vector = p2 - p1
        np.testing.assert_allclose(gap_vector, -delta * n, atol=1e-12)


def test_swapping_bodies_flips_normal_only(solved_poses):
    swapped = np.zeros(9)
    for pose, delta, out, _, _ in solved_poses[:50]:
        c1, R1, a1, c2, R2, a2 = pose
        delta_swapped = ellipsoid_ellipsoid_penetration(
            c2, R2, a2, c1, R1, a1, -out[0:3], swapped)
        assert delta_swapped == pytest.approx(delta, abs=1e-14)
        np.testing.assert_allclose(swapped[0:3], -out[0:3], atol=1e-9)
        np.testing.assert_allclose(swapped[3:6], out[6:9], atol=1e-9)


def test_warm_start_converges_in_few_iterations(solved_poses):
    rng = np.random.default_rng(5)
    warm_out, cold_out = np.zeros(9), np.zeros(9)
    cold_iterations, warm_iterations = [], []
    for pose, _, out, n_iter, _ in solved_poses:
        c1, R1, a1, c2, R2, a2 = pose
        # One time step of motion: 10 um translation and 1 mrad rotation of body 2.
        step = Rotation.from_rotvec(rng.normal(size=3) * 1e-3 / np.sqrt(3)).as_matrix()
        moved = (c1, R1, a1, c2 + rng.normal(size=3) * 1e-5 / np.sqrt(3), step @ R2, a2)
        delta_warm, it_warm, ok_warm = ellipsoid_ellipsoid_common_normal(
            *moved, out[0:3].copy(), warm_out, 20, 1e-10)
        delta_cold, _, _ = ellipsoid_ellipsoid_common_normal(
            *moved, np.zeros(3), cold_out, 20, 1e-10)
        assert ok_warm and it_warm <= 3
        assert delta_warm == pytest.approx(delta_cold, abs=1e-14)
        np.testing.assert_allclose(warm_out, cold_out, atol=1e-9)
        cold_iterations.append(n_iter)
        warm_iterations.append(it_warm)
    assert np.mean(warm_iterations) < np.mean(cold_iterations)
    print(f"\niterations: cold mean {np.mean(cold_iterations):.2f} max {max(cold_iterations)}; "
          f"warm mean {np.mean(warm_iterations):.2f} max {max(warm_iterations)}")


def test_unconverged_warm_start_is_flagged():
    pose = mixed_poses()[0]
    out = np.zeros(9)
    far_guess = np.cross(pose[3] - pose[0], [0.3, -0.2, 0.9])  # 90 degrees off
    _, n_iter, converged = ellipsoid_ellipsoid_common_normal(*pose, far_guess, out, 1, 1e-10)
    assert n_iter == 1 and not converged
