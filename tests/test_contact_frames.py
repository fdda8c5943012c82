"""Force limits per contact point: a frame, f_n,min and adhesion for each (k, i).

Terrain gives each foothold its own normal. The limits then hold one frame per point, and
both NMPCs and the convex MPC write (14) in each point's frame.
"""

import dataclasses

import numpy as np
import pytest
from test_nmpc_routes import PythonDAQP, _recorded

from so3loco.controller import (
    GROUND,
    NMPC,
    ROBOTS,
    WALL,
    ForceLimits,
    contact_frames,
    make_controller,
)


def _tilted_normals(rng, shape, max_tilt=0.35):
    """Unit normals ``shape + (3,)`` within ``max_tilt`` rad of +z."""
    tilt = rng.uniform(0.0, max_tilt, shape)
    azimuth = rng.uniform(-np.pi, np.pi, shape)
    return np.stack(
        [np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)], axis=-1
    )


def _per_point(problem, frames, f_pull=0.0):
    """``problem`` with per-point limits of ``frames (N, n_legs, 3, 3)``."""
    limits = ForceLimits.at_contacts(ROBOTS["quadruped"], frames, f_pull)
    return dataclasses.replace(problem, limits=limits, surface_frame=GROUND.frame)


def test_contact_frames_are_rotations_with_the_given_normals():
    rng = np.random.default_rng(0)
    normals = _tilted_normals(rng, (6, 4), max_tilt=1.2)
    frames = contact_frames(normals, GROUND.frame)
    assert frames.shape == (6, 4, 3, 3)
    eye = np.broadcast_to(np.eye(3), frames.shape)
    np.testing.assert_allclose(np.swapaxes(frames, -1, -2) @ frames, eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-12)
    np.testing.assert_allclose(frames[..., :, 2], normals, atol=1e-12)
    # the base normal gives the base frame, on the ground and on the wall
    np.testing.assert_array_equal(contact_frames(GROUND.normal[None], GROUND.frame)[0], np.eye(3))
    np.testing.assert_allclose(contact_frames(WALL.normal[None], WALL.frame)[0], WALL.frame)


def test_per_point_limits_equal_a_surface_s_when_every_frame_is_the_surface_s():
    robot = ROBOTS["quadruped"]
    for surface in (GROUND, WALL):
        one = ForceLimits.of(robot, surface)
        many = ForceLimits.at_contacts(
            robot, np.broadcast_to(surface.frame, (3, 4, 3, 3)), surface.f_pull
        )
        assert one.uniform and not many.uniform
        C1, lo1, hi1 = one.rows()
        C, lo, hi = many.rows()
        assert C.shape == (3, 4, 5, 3) and lo.shape == hi.shape == (3, 4, 5)
        np.testing.assert_array_equal(C, np.broadcast_to(C1, C.shape))
        np.testing.assert_array_equal(lo, np.broadcast_to(lo1, lo.shape))
        np.testing.assert_array_equal(hi, np.broadcast_to(hi1, hi.shape))
        a = np.random.default_rng(1).uniform(-1, 1, (3, 4, 3))
        np.testing.assert_allclose(many.from_unit(a), one.from_unit(a), rtol=0, atol=1e-12)
        f = one.from_unit(a) * 1.3
        contact = np.ones((3, 4), bool)
        np.testing.assert_allclose(
            many.project(f, contact), one.project(f, contact), rtol=0, atol=1e-12
        )


def test_each_point_s_cone_is_its_own():
    """from_unit lands inside the point's own pyramid, to_unit inverts it, project is feasible."""
    robot = ROBOTS["quadruped"]
    rng = np.random.default_rng(2)
    frames = contact_frames(_tilted_normals(rng, (5, 4)), GROUND.frame)
    pull = np.where(rng.uniform(size=(5, 4)) < 0.5, 200.0, 0.0)  # some feet adhere
    limits = ForceLimits.at_contacts(robot, frames, pull)
    assert np.all(limits.fn_min[pull > 0] == -200.0)
    assert np.all(limits.fn_min[pull == 0] == robot.f_min)
    C, lo, hi = limits.rows()
    a = rng.uniform(-1, 1, (5, 4, 3))
    f = limits.from_unit(a)
    rows = np.einsum("kirj,kij->kir", C, f)
    assert np.all(rows >= lo - 1e-9) and np.all(rows <= hi + 1e-9)
    np.testing.assert_allclose(limits.to_unit(f), a, rtol=0, atol=1e-9)
    # the same force is infeasible for some other point's cone: the frames matter
    other = np.einsum("kirj,kij->kir", C[::-1], f)
    assert np.any((other < lo - 1e-6) | (other > hi + 1e-6))
    far = 3.0 * rng.normal(size=(5, 4, 3)) * robot.f_max
    rows = np.einsum("kirj,kij->kir", C, limits.project(far, np.ones((5, 4), bool)))
    assert np.all(rows >= lo - 1e-9) and np.all(rows <= hi + 1e-9)
    # one step's limits
    step = limits.at(2)
    np.testing.assert_array_equal(step.frame, frames[2])
    np.testing.assert_array_equal(step.from_unit(a[2]), f[2])


def test_stacked_rows_are_block_diagonal_in_the_point_s_frame():
    robot = ROBOTS["quadruped"]
    rng = np.random.default_rng(3)
    frames = contact_frames(_tilted_normals(rng, (2, 4)), GROUND.frame)
    limits = ForceLimits.at_contacts(robot, frames)
    ks, legs = np.array([0, 0, 1]), np.array([1, 3, 2])
    basis = contact_frames(_tilted_normals(rng, (1,)), GROUND.frame)[0]
    C, lo, hi = limits.stacked_rows(ks, legs, basis)
    c, lo_p, hi_p = limits.rows()
    assert C.shape == (15, 9)
    for j, (k, i) in enumerate(zip(ks, legs, strict=True)):
        np.testing.assert_allclose(C[5 * j : 5 * j + 5, 3 * j : 3 * j + 3], c[k, i] @ basis)
        np.testing.assert_array_equal(lo[5 * j : 5 * j + 5], lo_p[k, i])
        np.testing.assert_array_equal(hi[5 * j : 5 * j + 5], hi_p[k, i])
    C[np.kron(np.eye(3, dtype=bool), np.ones((5, 3), bool))] = 0.0
    assert not np.any(C)


def test_a_per_point_problem_needs_its_surface_frame():
    robot, problems = _recorded("so3loco/QuadrupedSRB-v0", steps=1, command=(0.5, 0.0, 0.0))
    prob = problems[0][1]
    frames = np.broadcast_to(GROUND.frame, prob.contact.shape + (3, 3))
    with pytest.raises(ValueError, match="surface_frame"):
        dataclasses.replace(prob, limits=ForceLimits.at_contacts(robot, frames), surface_frame=None)


@pytest.fixture(scope="module")
def trot_problems():
    return _recorded("so3loco/QuadrupedSRB-v0", steps=20, command=(1.0, 0.0, 0.0))


def test_the_nmpcs_solve_per_point_limits_as_the_surface_s_when_the_frames_agree(trot_problems):
    robot, problems = trot_problems
    for make in (lambda: NMPC(robot), lambda: NMPC(robot, backend=PythonDAQP())):
        one, many = make(), make()
        for state, prob in problems:
            frames = np.broadcast_to(GROUND.frame, prob.contact.shape + (3, 3))
            a, b = one.solve(state, prob), many.solve(state, _per_point(prob, frames))
            np.testing.assert_allclose(b.forces, a.forces, rtol=0, atol=1e-9)
            assert (a.iterations, a.status) == (b.iterations, b.status)


def test_compiled_equals_python_qp_route_with_tilted_frames_and_every_force_in_its_cone(
    trot_problems,
):
    robot, problems = trot_problems
    rng = np.random.default_rng(4)
    ref, fast, flat_nmpc = NMPC(robot, backend=PythonDAQP()), NMPC(robot), NMPC(robot)
    convex = make_controller("convex_mpc", robot)
    broken = 0
    for state, prob in problems:
        frames = contact_frames(_tilted_normals(rng, prob.contact.shape), GROUND.frame)
        tilted = _per_point(prob, frames)
        a, b = ref.solve(state, tilted), fast.solve(state, tilted)
        np.testing.assert_allclose(b.forces, a.forces, rtol=0, atol=1e-6)
        assert (a.iterations, a.status, a.fallback) == (b.iterations, b.status, b.fallback)
        C, lo, hi = tilted.limits.rows()
        for sol in (a, convex.solve(state, tilted)):
            assert not sol.fallback
            rows = np.einsum("kirj,kij->kir", C, sol.forces)[prob.contact]
            assert np.all(rows >= lo[prob.contact] - 1e-5)
            assert np.all(rows <= hi[prob.contact] + 1e-5)
            assert np.all(sol.forces[~prob.contact] == 0.0)
        flat = flat_nmpc.solve(state, prob)
        rows = np.einsum("kirj,kij->kir", C, flat.forces)[prob.contact]
        broken += np.any((rows < lo[prob.contact] - 1e-6) | (rows > hi[prob.contact] + 1e-6))
    assert broken > 0  # the tilted cones bind: the flat solve's forces break some of them


@pytest.mark.parametrize("per_point", [False, True])
def test_projection_clips_the_normal_force_then_the_tangential_to_the_pyramid(per_point):
    rng = np.random.default_rng(4)
    robot = ROBOTS["quadruped"]
    if per_point:
        frames = contact_frames(_tilted_normals(rng, (6, 4)), GROUND.frame)
        pull = np.where(rng.random((6, 4)) < 0.5, 0.0, 300.0)
        limits = ForceLimits.at_contacts(robot, frames, pull)
    else:
        limits, frames, pull = ForceLimits.of(robot, WALL), WALL.frame, WALL.f_pull
    forces = rng.normal(0.0, 400.0, (6, 4, 3))
    contact = rng.random((6, 4)) < 0.7
    out = limits.project(forces, contact)
    # the definition, written out: local forces, f_n clipped, f_t clipped to μ (f_n + f_pull)
    local = forces[..., None, :] @ np.broadcast_to(frames, (6, 4, 3, 3))
    local = local[..., 0, :]
    fn = np.clip(local[..., 2], limits.fn_min, limits.fn_max)
    cap = limits.mu * (fn + limits.f_pull)
    ft = np.clip(local[..., :2], -cap[..., None], cap[..., None])
    world = (
        np.broadcast_to(frames, (6, 4, 3, 3)) @ np.concatenate([ft, fn[..., None]], -1)[..., None]
    )
    expected = np.where(contact[..., None], world[..., 0], 0.0)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-9)
    assert np.all(out[~contact] == 0.0) and not np.allclose(out[contact], forces[contact])


def _four_feet_limits(kind: str, rng) -> ForceLimits:
    """The quadruped's limits at four feet: the ground's, the wall's, or per point (tilted
    frames, two feet with adhesion)."""
    robot = ROBOTS["quadruped"]
    if kind == "per_point":
        frames = contact_frames(_tilted_normals(rng, (4,)), GROUND.frame)
        return ForceLimits.at_contacts(robot, frames, np.array([0.0, 300.0, 0.0, 300.0]))
    return ForceLimits.of(robot, GROUND if kind == "ground" else WALL)


def _force_map_oracle(actuation, action, limits, contact, base):
    """(14), (15) and the action maps written out in numpy, foot by foot (the definitions in
    ``controller/surface.py``'s and ``envs/actions.py``'s docstrings)."""
    n = len(contact)
    fn_min, f_pull, frames = limits.points((n,))
    a = np.asarray(action, dtype=float).reshape(n, 3)
    mode = actuation.mode
    out = np.zeros((n, 3))
    if not mode.forces and not mode.solves:
        return out
    for i in range(n):
        if not contact[i]:
            continue
        F, c = frames[i], np.clip(a[i], -1.0, 1.0)
        if mode.forces:
            fn = fn_min[i] + 0.5 * (c[2] + 1.0) * (limits.fn_max - fn_min[i])
            f = F @ np.array([*(c[:2] * limits.mu * (fn + f_pull[i])), fn])
        else:
            scale = 0.0 if mode.joints else actuation.force_residual_scale
            f = base[i] + scale * (actuation.surface_frame @ c)
        local = F.T @ f
        local[2] = min(max(local[2], fn_min[i]), limits.fn_max)
        cap = limits.mu * (local[2] + f_pull[i])
        local[:2] = np.clip(local[:2], -cap, cap)
        out[i] = F @ local
    return out


@pytest.mark.parametrize("limits_kind", ["ground", "wall", "per_point"])
@pytest.mark.parametrize("mode", ["grf", "residual", "joint_residual", "joint_pd"])
def test_compiled_force_map_is_its_definition(limits_kind, mode):
    """The env's force map in one compiled call (``Actuation.forces``) gives what the maps'
    definitions give, written out in numpy here, for actions inside and far outside the box,
    on the plane, the wall and per-point frames with mixed adhesion."""
    from so3loco.envs.actions import ACTION_MODES, Actuation

    rng = np.random.default_rng(11)
    robot = ROBOTS["quadruped"]
    limits = _four_feet_limits(limits_kind, rng)
    actuation = Actuation(ACTION_MODES[mode], robot.f_max, WALL.frame, residual_scale=0.3)
    changed = 0
    for _ in range(50):
        action = rng.uniform(-3.0, 3.0, 12)
        contact = rng.random(4) < 0.7
        base = rng.normal(0.0, 300.0, (4, 3))
        out = actuation.forces(action, limits, contact, base)
        expected = _force_map_oracle(actuation, action, limits, contact, base)
        np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-9)
        assert np.all(out[~contact] == 0.0)
        changed += not np.allclose(out[contact], base[contact])
    assert mode == "joint_pd" or changed > 0  # the projection or the action changed forces


def test_per_point_limits_refuse_another_point_count():
    frames = contact_frames(_tilted_normals(np.random.default_rng(0), (4,)), GROUND.frame)
    limits = ForceLimits.at_contacts(ROBOTS["quadruped"], frames)
    with pytest.raises(ValueError, match="asked for 3 points"):
        limits.per_point(3)


@pytest.mark.parametrize("limits_kind", ["ground", "wall", "per_point"])
def test_the_qp_rows_are_the_pyramid_of_14_by_its_corners(limits_kind):
    """An oracle that shares nothing with ``ForceLimits.rows``: forces built in each point's
    frame from the pyramid's definition, |f_t,j| ≤ μ (f_n + f_pull), f_n,min ≤ f_n ≤ f_max:
    just inside the faces and corners they meet the rows, just outside they break one."""
    rng = np.random.default_rng(3)
    limits = _four_feet_limits(limits_kind, rng)
    fn_min, f_pull, frames = limits.points((4,))
    C, lo, hi = limits.rows()
    C = np.broadcast_to(C, (4, 5, 3))
    lo, hi = np.broadcast_to(lo, (4, 5)), np.broadcast_to(hi, (4, 5))
    for i in range(4):
        for _ in range(30):
            fn = rng.uniform(max(fn_min[i], 1.0), limits.fn_max)
            cap = limits.mu * (fn + f_pull[i])
            corner = rng.choice([-1.0, 1.0], size=2) * cap  # a corner of the pyramid at fn
            for scale, inside in ((1.0 - 1e-6, True), (1.0 + 1e-3, False)):
                t = corner * np.array([scale, rng.uniform(0.0, 1.0)])
                f = frames[i] @ np.array([t[0], t[1], fn])
                rows = C[i] @ f
                ok = np.all(rows >= lo[i] - 1e-9) and np.all(rows <= hi[i] + 1e-9)
                assert ok == inside, (limits_kind, i, scale)
            below = frames[i] @ np.array([0.0, 0.0, fn_min[i] - 1.0])
            above = frames[i] @ np.array([0.0, 0.0, limits.fn_max + 1.0])
            for f in (below, above):
                rows = C[i] @ f
                assert not (np.all(rows >= lo[i] - 1e-9) and np.all(rows <= hi[i] + 1e-9))
