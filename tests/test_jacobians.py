"""Every analytic Jacobian against central finite differences on the manifold."""

import numpy as np
import pytest

from so3loco.controller import so3
from so3loco.controller.dynamics import (
    BodyState,
    SRBModel,
    Trajectory,
    dynamics_jacobians,
    residual,
    residual_jacobian,
    rollout,
)
from so3loco.controller.robots import ROBOTS

EPS = 1e-6
TOL = 1e-6


def _rot_y(a):
    return so3.exp(np.array([0.0, a, 0.0]))


def _cases():
    rng = np.random.default_rng(7)
    cases = []
    for _ in range(6):
        cases.append(("random", so3.exp(rng.normal(size=3)), so3.exp(rng.normal(size=3))))
    # R_dᵀ R̄ close to a half turn
    base = so3.exp(rng.normal(size=3))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    cases.append(("near_pi", base @ so3.exp((np.pi - 1e-3) * axis), base))
    cases.append(
        ("pitch+90", _rot_y(np.pi / 2) @ so3.exp(0.01 * rng.normal(size=3)), _rot_y(np.pi / 2))
    )
    cases.append(
        ("pitch-90", _rot_y(-np.pi / 2), _rot_y(-np.pi / 2) @ so3.exp(0.2 * rng.normal(size=3)))
    )
    return cases


CASES = _cases()


def _retract(x: BodyState, dx: np.ndarray) -> BodyState:
    return BodyState(x.R @ so3.exp(dx[0:3]), x.w + dx[3:6], x.p + dx[6:9], x.v + dx[9:12])


def _minus(a: Trajectory, b: Trajectory, k: int) -> np.ndarray:
    return np.concatenate(
        [so3.log(b.R[k].T @ a.R[k]), a.w[k] - b.w[k], a.p[k] - b.p[k], a.v[k] - b.v[k]]
    )


def _rel(fd, an):
    return np.linalg.norm(fd - an) / max(np.linalg.norm(an), 1e-12)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_dynamics_jacobians_31_32(robot, case):
    _, R, _ = case
    rob = ROBOTS[robot]
    rng = np.random.default_rng(abs(hash((robot, case[0]))) % 2**32)
    model = SRBModel(rob.mass, rob.inertia_matrix, 0.025)
    n = rob.n_legs
    x = BodyState(R, rng.normal(size=3) * 2.0, rng.normal(size=3), rng.normal(size=3))
    F = rng.normal(size=(1, n, 3)) * 100 + np.array([0, 0, 200.0])
    r = rng.normal(size=(1, n, 3)) * 0.3
    nominal = rollout(model, x, F, r)
    A, B = dynamics_jacobians(model, nominal, F, r)
    fd_A = np.zeros((12, 12))
    for j in range(12):
        d = np.zeros(12)
        d[j] = EPS
        plus = rollout(model, _retract(x, d), F, r)
        minus = rollout(model, _retract(x, -d), F, r)
        fd_A[:, j] = (_minus(plus, nominal, 1) - _minus(minus, nominal, 1)) / (2 * EPS)
    fd_B = np.zeros((12, 3 * n))
    for j in range(3 * n):
        dF = np.zeros(3 * n)
        dF[j] = EPS
        plus = rollout(model, x, F + dF.reshape(1, n, 3), r)
        minus = rollout(model, x, F - dF.reshape(1, n, 3), r)
        fd_B[:, j] = (_minus(plus, nominal, 1) - _minus(minus, nominal, 1)) / (2 * EPS)
    assert _rel(fd_A, A[0]) < TOL
    assert _rel(fd_B, B[0]) < TOL
    # blockwise too, so a small block cannot hide behind a large one
    for rows in (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)):
        assert np.linalg.norm(fd_A[rows] - A[0][rows]) <= TOL * max(np.linalg.norm(A[0][rows]), 1)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_residual_jacobian_21(case):
    _, R, R_d = case
    rng = np.random.default_rng(11)
    w_d = rng.normal(size=3)
    x = BodyState(R, rng.normal(size=3), rng.normal(size=3), rng.normal(size=3))
    ref = dict(
        R_d=np.stack([np.eye(3), R_d]),
        w_d=np.stack([np.zeros(3), w_d]),
        p_d=rng.normal(size=(2, 3)),
        v_d=rng.normal(size=(2, 3)),
    )

    def traj_of(s):
        return Trajectory(
            np.stack([np.eye(3), s.R]),
            np.stack([np.zeros(3), s.w]),
            np.stack([np.zeros(3), s.p]),
            np.stack([np.zeros(3), s.v]),
        )

    nominal = traj_of(x)
    h = residual(nominal, **ref)
    jac = residual_jacobian(nominal, h, ref["w_d"])[0]
    fd = np.zeros((12, 12))
    for j in range(12):
        d = np.zeros(12)
        d[j] = EPS
        hp = residual(traj_of(_retract(x, d)), **ref)[0]
        hm = residual(traj_of(_retract(x, -d)), **ref)[0]
        fd[:, j] = (hp - hm) / (2 * EPS)
    assert _rel(fd, jac) < TOL


def test_multi_step_rollout_matches_linearisation():
    """The composed Jacobians predict a small perturbation's effect N steps ahead (8)–(9)."""
    rob = ROBOTS["quadruped"]
    rng = np.random.default_rng(5)
    model = SRBModel(rob.mass, rob.inertia_matrix, 0.025)
    N = 12
    x = BodyState(
        so3.exp(rng.normal(size=3)), rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    )
    F = rng.normal(size=(N, 4, 3)) * 50 + np.array([0, 0, 100.0])
    r = rng.normal(size=(N, 4, 3)) * 0.3
    nominal = rollout(model, x, F, r)
    A, B = dynamics_jacobians(model, nominal, F, r)
    dF = rng.normal(size=(N, 4, 3)) * 1e-4
    y = np.zeros(12)
    for k in range(N):
        y = A[k] @ y + B[k] @ dF[k].ravel()
    plus = _minus(rollout(model, x, F + dF, r), nominal, N)
    minus = _minus(rollout(model, x, F - dF, r), nominal, N)
    actual = 0.5 * (plus - minus)  # central: the second-order terms cancel
    assert np.linalg.norm(actual - y) <= 1e-6 * np.linalg.norm(y)


def test_condensed_qp_is_the_dense_gauss_newton_qp_with_anisotropic_weights():
    """The condensing (qp.condense) and the weights (6)–(7) against the dense products they
    stand for, ``H = Gᵀ Hxᵀ Q̃ Hx G + R̃`` and ``g = Gᵀ Hxᵀ Q̃ h + r``, with G the stacked
    products of A and B and a Q̃ whose orientation weights differ per axis (an isotropic Q̃_φ
    would hide a sign error in J_r⁻¹'s ½K: K is skew, and its part cancels in Hxᵀ Hx)."""
    from so3loco.controller.dynamics import gauss_newton_weights, residual_jacobians
    from so3loco.controller.mpc.qp import condense

    rob = ROBOTS["quadruped"]
    rng = np.random.default_rng(11)
    model = SRBModel(rob.mass, rob.inertia_matrix, 0.025)
    N, L = 6, 4
    x = BodyState(
        so3.exp(rng.normal(size=3)), rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    )
    F = rng.normal(size=(N, L, 3)) * 50 + np.array([0, 0, 100.0])
    r = rng.normal(size=(N, L, 3)) * 0.3
    traj = rollout(model, x, F, r)
    ref = {
        "R_d": so3.exp(rng.normal(size=(N + 1, 3))),
        "w_d": rng.normal(size=(N + 1, 3)),
        "p_d": rng.normal(size=(N + 1, 3)),
        "v_d": rng.normal(size=(N + 1, 3)),
    }
    h = residual(traj, ref["R_d"], ref["w_d"], ref["p_d"], ref["v_d"])
    q = np.array([3.0, 0.2, 1.7, 0.5, 0.01, 0.3, 1.0, 2.0, 50.0, 0.1, 0.4, 1e-3])
    contact = rng.uniform(size=(N, L)) < 0.6
    ks, legs = np.nonzero(contact)
    A, B = dynamics_jacobians(model, traj, F, r)
    Bu = np.concatenate([B[k][:, 3 * i : 3 * i + 3] for k, i in zip(ks, legs, strict=True)], 1)
    col_start = np.concatenate([[0], np.cumsum(3 * contact.sum(axis=1))]).astype(np.int64)
    n_u = 3 * len(ks)
    r_diag = rng.uniform(1e-6, 1e-3, n_u)
    r_lin = rng.normal(size=n_u)

    Hx = residual_jacobian(traj, h, ref["w_d"])
    Qpp_dense = np.einsum("kji,j,kjl->kil", Hx, q, Hx)
    qy_dense = np.einsum("kji,j,kj->ki", Hx, q, h)
    Qpp, qy = gauss_newton_weights(residual_jacobians(traj.R, h, ref["w_d"]), h, q)
    np.testing.assert_allclose(Qpp, Qpp_dense, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(qy, qy_dense, rtol=1e-12, atol=1e-12)

    G = np.zeros((N, 12, n_u))
    for k in range(N):
        if k:
            G[k] = A[k] @ G[k - 1]
        G[k][:, col_start[k] : col_start[k + 1]] += Bu[:, col_start[k] : col_start[k + 1]]
    H_dense = np.einsum("kia,kij,kjb->ab", G, Qpp_dense, G) + np.diag(r_diag)
    g_dense = np.einsum("kia,ki->a", G, qy_dense) + r_lin
    H, g, G_c = condense(A, Bu, col_start, Qpp, qy, r_diag, r_lin)
    np.testing.assert_allclose(G_c, G, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(H, H_dense, rtol=1e-9, atol=1e-9 * np.abs(H_dense).max())
    np.testing.assert_allclose(g, g_dense, rtol=1e-9, atol=1e-9 * np.abs(g_dense).max())
