"""The NMPC of :mod:`so3loco.controller.nmpc` with its dense algebra compiled by numba.

Same algorithm, same stopping rule, same warm start and fallback, the same QP back-end objects;
what changes is who does the arithmetic. Two compiled kernels replace the numpy passes of
one Gauss-Newton iteration:

* :func:`_evaluate`: the rollout (11), the residual (12) at steps 1..N and the cost (1) of a
  force plan: one call per line-search trial.
* :func:`_condense`: the Jacobians (21), (31), (32) along the rollout and the condensed QP
  ``H = Gᵀ Q'' G + R̃``, ``g = Gᵀ Q' h + R̃ (U − U_d)`` with ``G`` the stacked sensitivities,
  by structure: G forward with A's blocks, then H and g by a backward recursion
  ``P_j = Q''_j + A_{j+1}ᵀ P_{j+1} A_{j+1}``: H's block column j is ``G_jᵀ P_j B_j``.

With the DAQP back-end (the default) the whole of Algorithm 1 is one compiled call: DAQP's C
``daqp_quadprog`` is called from inside it. A solve's first QP starts cold and each later
one from the active set of the one before (``NumbaNMPC.warm_qp``; the numpy NMPC warm-starts
DAQP's duals from the last solve with the same layout; the QP's solution is the same either
way, unique as H is positive definite), and Python only checks the input, builds the
warm start and wraps the result. With another back-end object (OSQP, or a test's), or a
DAQP whose struct layout is not known, it solves as the numpy NMPC does. The numpy
:class:`~.nmpc.NMPC` stays the readable reference; ``tests/test_nmpc_numba.py`` checks this
one returns its forces to 1e-6 N with the same iterations and status on recorded closed-loop
problems of every robot, gait and surface. Compilation is cached on disk (numba
``cache=True``); the first use in a fresh checkout compiles for a few seconds.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from . import qp as qpmod
from .base import Solution, register_controller
from .dynamics import ROTATION_TOL, BodyState, Trajectory
from .nmpc import NMPC, NMPCConfig
from .reference import MPCProblem
from .so3 import _SMALL
from .so3_numba import log_into as _log
from .threads import one_blas_thread

__all__ = ["NumbaNMPC"]

_NO_PLAN = np.zeros((0, 0, 3))  # the warm start's "no last plan"


@njit(cache=True)
def _evaluate(
    R0, w0, p0, v0, F, lever, mass, inertia, inertia_inv, gravity, dt, Rd, wd, pd, vd, q, Fd, r_axis
):
    """Rollout (11) from x₀ under ``F (N, L, 3)``, residual (12) ``(N, 12)`` and cost (1).

    Returns ``R (N+1, 3, 3), w, p, v (N+1, 3), h (N, 12), cost``.
    """
    n, n_legs = F.shape[0], F.shape[1]
    R = np.empty((n + 1, 3, 3))
    w = np.empty((n + 1, 3))
    p = np.empty((n + 1, 3))
    v = np.empty((n + 1, 3))
    R[0] = R0
    w[0] = w0
    p[0] = p0
    v[0] = v0
    tau = np.empty(3)
    acc = np.empty(3)
    body = np.empty(3)
    for k in range(n):
        tau[:] = 0.0
        acc[:] = 0.0
        for i in range(n_legs):
            fx, fy, fz = F[k, i, 0], F[k, i, 1], F[k, i, 2]
            rx, ry, rz = lever[k, i, 0], lever[k, i, 1], lever[k, i, 2]
            tau[0] += ry * fz - rz * fy
            tau[1] += rz * fx - rx * fz
            tau[2] += rx * fy - ry * fx
            acc[0] += fx
            acc[1] += fy
            acc[2] += fz
        for j in range(3):
            a = acc[j] / mass + gravity[j]
            p[k + 1, j] = p[k, j] + v[k, j] * dt + 0.5 * dt * dt * a
            v[k + 1, j] = v[k, j] + a * dt
        # body-frame torque Rᵀτ minus w × I w, then (11a), (11b)
        for j in range(3):
            body[j] = R[k, 0, j] * tau[0] + R[k, 1, j] * tau[1] + R[k, 2, j] * tau[2]
        wx, wy, wz = w[k, 0], w[k, 1], w[k, 2]
        lx = inertia[0, 0] * wx + inertia[0, 1] * wy + inertia[0, 2] * wz
        ly = inertia[1, 0] * wx + inertia[1, 1] * wy + inertia[1, 2] * wz
        lz = inertia[2, 0] * wx + inertia[2, 1] * wy + inertia[2, 2] * wz
        cx = body[0] - (wy * lz - wz * ly)
        cy = body[1] - (wz * lx - wx * lz)
        cz = body[2] - (wx * ly - wy * lx)
        x, y, z = wx * dt, wy * dt, wz * dt
        th2 = x * x + y * y + z * z
        if th2 < 1e-8:
            a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
            b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
        else:
            th = math.sqrt(th2)
            a = math.sin(th) / th
            b = (1.0 - math.cos(th)) / th2
        e00, e01, e02 = 1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y
        e10, e11, e12 = b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x
        e20, e21, e22 = b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)
        for row in range(3):
            r0, r1, r2 = R[k, row, 0], R[k, row, 1], R[k, row, 2]
            R[k + 1, row, 0] = r0 * e00 + r1 * e10 + r2 * e20
            R[k + 1, row, 1] = r0 * e01 + r1 * e11 + r2 * e21
            R[k + 1, row, 2] = r0 * e02 + r1 * e12 + r2 * e22
        w[k + 1, 0] = wx + dt * (
            inertia_inv[0, 0] * cx + inertia_inv[0, 1] * cy + inertia_inv[0, 2] * cz
        )
        w[k + 1, 1] = wy + dt * (
            inertia_inv[1, 0] * cx + inertia_inv[1, 1] * cy + inertia_inv[1, 2] * cz
        )
        w[k + 1, 2] = wz + dt * (
            inertia_inv[2, 0] * cx + inertia_inv[2, 1] * cy + inertia_inv[2, 2] * cz
        )
    h = np.empty((n, 12))
    M = np.empty((3, 3))
    phi = np.empty(3)
    cost = 0.0
    for k in range(n):
        s = k + 1
        for a_ in range(3):
            for b_ in range(3):
                M[a_, b_] = (
                    Rd[s, 0, a_] * R[s, 0, b_]
                    + Rd[s, 1, a_] * R[s, 1, b_]
                    + Rd[s, 2, a_] * R[s, 2, b_]
                )
        _log(M, phi)
        for j in range(3):
            h[k, j] = phi[j]
            h[k, 3 + j] = w[s, j] - (
                R[s, 0, j] * wd[s, 0] + R[s, 1, j] * wd[s, 1] + R[s, 2, j] * wd[s, 2]
            )
            h[k, 6 + j] = p[s, j] - pd[s, j]
            h[k, 9 + j] = v[s, j] - vd[s, j]
        for j in range(12):
            cost += 0.5 * q[j] * h[k, j] * h[k, j]
    for k in range(n):
        for i in range(n_legs):
            for j in range(3):
                d = F[k, i, j] - Fd[k, i, j]
                cost += 0.5 * r_axis[j] * d * d
    return R, w, p, v, h, cost


@njit(cache=True, inline="always")
def _hat(a, out):
    out[0, 0] = 0.0
    out[0, 1] = -a[2]
    out[0, 2] = a[1]
    out[1, 0] = a[2]
    out[1, 1] = 0.0
    out[1, 2] = -a[0]
    out[2, 0] = -a[1]
    out[2, 1] = a[0]
    out[2, 2] = 0.0


@njit(cache=True)
def _condense(
    R,
    w,
    F,
    lever,
    h,
    wd,
    q,
    mass,
    inertia,
    inertia_inv,
    dt,
    stance_k,
    stance_i,
    col_start,
    r_diag,
    r_lin,
):
    """Jacobians along the rollout and the condensed QP ``(H, g, G)``.

    ``stance_k, stance_i (n_f,)``: the (step, leg) of each force variable triple, row-major;
    ``col_start (N+1,)``: where step k's variables start in δU; ``r_diag, r_lin (n_u,)``: R̃ and
    R̃ (U − U_d). Returns ``H (n_u, n_u)`` (symmetrised), ``g (n_u,)``, ``G (N, 12, n_u)``.
    """
    n = F.shape[0]
    n_legs = F.shape[1]
    n_u = 3 * stance_k.shape[0]
    G = np.zeros((n, 12, n_u))
    H = np.zeros((n_u, n_u))
    g = np.zeros(n_u)
    As = np.zeros((n, 12, 12))  # A_k = ∂f_k/∂δx (31), k ≥ 1 (y_0 = 0 needs no A_0)
    Qs = np.zeros((n, 12, 12))  # Q''_k on y_{k+1}
    qys = np.zeros((n, 12))  # Q'_k h_k on y_{k+1}
    Bk = np.zeros((12, 3))
    Hx = np.zeros((12, 12))
    K = np.zeros((3, 3))
    K2 = np.zeros((3, 3))
    tmp3 = np.zeros(3)
    M = np.zeros((3, 3))
    T = np.zeros((3, 3))
    WG = np.zeros((12, n_u))
    for k in range(n):
        end = col_start[k + 1]
        # -- G_k = A_k G_{k-1} + B_k on step k's columns (A_0 is not needed: y_0 = 0) --
        if k > 0:
            Rk = R[k]
            # τ̄ (world) and Rᵀ τ̄
            tx = 0.0
            ty = 0.0
            tz = 0.0
            for i in range(n_legs):
                rx, ry, rz = lever[k, i, 0], lever[k, i, 1], lever[k, i, 2]
                fx, fy, fz = F[k, i, 0], F[k, i, 1], F[k, i, 2]
                tx += ry * fz - rz * fy
                ty += rz * fx - rx * fz
                tz += rx * fy - ry * fx
            for j in range(3):
                tmp3[j] = Rk[0, j] * tx + Rk[1, j] * ty + Rk[2, j] * tz
            # Exp(w̄Δt) and J_r(w̄Δt)
            x, y, z = w[k, 0] * dt, w[k, 1] * dt, w[k, 2] * dt
            th2 = x * x + y * y + z * z
            th = math.sqrt(th2)
            if th < _SMALL:
                ca = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
                cb = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
                cc = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0
            else:
                ca = math.sin(th) / th
                cb = (1.0 - math.cos(th)) / th2
                cc = (th - math.sin(th)) / (th2 * th)
            K[0, 0], K[0, 1], K[0, 2] = 0.0, -z, y
            K[1, 0], K[1, 1], K[1, 2] = z, 0.0, -x
            K[2, 0], K[2, 1], K[2, 2] = -y, x, 0.0
            for a_ in range(3):
                for b_ in range(3):
                    K2[a_, b_] = K[a_, 0] * K[0, b_] + K[a_, 1] * K[1, b_] + K[a_, 2] * K[2, b_]
            A = As[k]
            for a_ in range(3):
                for b_ in range(3):
                    eye = 1.0 if a_ == b_ else 0.0
                    A[b_, a_] = eye + ca * K[a_, b_] + cb * K2[a_, b_]  # Eᵀ
                    A[a_, 3 + b_] = dt * (eye - cb * K[a_, b_] + cc * K2[a_, b_])  # J_r Δt
            _hat(tmp3, M)
            for a_ in range(3):
                for b_ in range(3):
                    A[3 + a_, b_] = dt * (
                        inertia_inv[a_, 0] * M[0, b_]
                        + inertia_inv[a_, 1] * M[1, b_]
                        + inertia_inv[a_, 2] * M[2, b_]
                    )
            # 𝕀 − Δt I⁻¹ (hat(w̄) I − hat(I w̄))
            wv = w[k]
            _hat(wv, K)
            for j in range(3):
                tmp3[j] = inertia[j, 0] * wv[0] + inertia[j, 1] * wv[1] + inertia[j, 2] * wv[2]
            _hat(tmp3, K2)
            for a_ in range(3):
                for b_ in range(3):
                    T[a_, b_] = (
                        K[a_, 0] * inertia[0, b_]
                        + K[a_, 1] * inertia[1, b_]
                        + K[a_, 2] * inertia[2, b_]
                        - K2[a_, b_]
                    )
            for a_ in range(3):
                for b_ in range(3):
                    val = (
                        inertia_inv[a_, 0] * T[0, b_]
                        + inertia_inv[a_, 1] * T[1, b_]
                        + inertia_inv[a_, 2] * T[2, b_]
                    )
                    A[3 + a_, 3 + b_] = (1.0 if a_ == b_ else 0.0) - dt * val
            for j in range(6):
                A[6 + j, 6 + j] = 1.0
            for j in range(3):
                A[6 + j, 9 + j] = dt
            # G_k = A_k G_{k-1} with A's blocks: (φ, w) rows mix among themselves, p gets
            # v Δt, v stays
            prev_end = col_start[k]
            for c in range(prev_end):
                for a_ in range(6):
                    acc = 0.0
                    for b_ in range(6):
                        acc += A[a_, b_] * G[k - 1, b_, c]
                    G[k, a_, c] = acc
                for a_ in range(3):
                    G[k, 6 + a_, c] = G[k - 1, 6 + a_, c] + dt * G[k - 1, 9 + a_, c]
                    G[k, 9 + a_, c] = G[k - 1, 9 + a_, c]
        # step k's own columns: ∂f_k/∂u on its stance forces (32)
        Rk = R[k]
        for a_ in range(3):
            for b_ in range(3):
                M[a_, b_] = 0.0
                for c in range(3):
                    M[a_, b_] += inertia_inv[a_, c] * Rk[b_, c]  # I⁻¹ R̄ᵀ
        for f in range(col_start[k] // 3, end // 3):
            i = stance_i[f]
            _hat(lever[k, i], K)
            Bk[:, :] = 0.0
            for a_ in range(3):
                for b_ in range(3):
                    Bk[3 + a_, b_] = dt * (
                        M[a_, 0] * K[0, b_] + M[a_, 1] * K[1, b_] + M[a_, 2] * K[2, b_]
                    )
                Bk[6 + a_, a_] = 0.5 * dt * dt / mass
                Bk[9 + a_, a_] = dt / mass
            for a_ in range(12):
                for b_ in range(3):
                    G[k, a_, 3 * f + b_] += Bk[a_, b_]
        # -- the residual's Jacobian (21) at state k+1 and Q'', Q'h --
        s = k + 1
        Hx[:, :] = 0.0
        for j in range(3, 12):
            Hx[j, j] = 1.0
        phi = h[k, 0:3]
        th2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
        th = math.sqrt(th2)
        if th < _SMALL:
            cinv = 1.0 / 12.0 + th2 / 720.0 + th2 * th2 / 30240.0
        else:
            cinv = 1.0 / th2 - 1.0 / (2.0 * th * math.tan(0.5 * th))
        _hat(phi, K)
        for a_ in range(3):
            for b_ in range(3):
                K2[a_, b_] = K[a_, 0] * K[0, b_] + K[a_, 1] * K[1, b_] + K[a_, 2] * K[2, b_]
                Hx[a_, b_] = (1.0 if a_ == b_ else 0.0) + 0.5 * K[a_, b_] + cinv * K2[a_, b_]
        for j in range(3):
            tmp3[j] = R[s, 0, j] * wd[s, 0] + R[s, 1, j] * wd[s, 1] + R[s, 2, j] * wd[s, 2]
        _hat(tmp3, M)
        for a_ in range(3):
            for b_ in range(3):
                Hx[3 + a_, b_] = -M[a_, b_]
        # Q'' = Hxᵀ Q̃ Hx and Q'h = Hxᵀ Q̃ h: Hx is 𝕀 but for its (φ, φ) and (w, φ) blocks,
        # so only the leading 6×6 block of Q'' is not diagonal
        Qpp = Qs[k]
        qy = qys[k]
        for a_ in range(6):
            for b_ in range(6):
                acc = 0.0
                for j in range(6):
                    acc += Hx[j, a_] * q[j] * Hx[j, b_]
                Qpp[a_, b_] = acc
            acc = 0.0
            for j in range(6):
                acc += Hx[j, a_] * q[j] * h[k, j]
            qy[a_] = acc
        for a_ in range(6, 12):
            Qpp[a_, a_] = q[a_]
            qy[a_] = q[a_] * h[k, a_]
    # -- backward: P_j = Q''_j + A_{j+1}ᵀ P_{j+1} A_{j+1}, λ_j = Q'_j h_j + A_{j+1}ᵀ λ_{j+1} --
    # then H's block column j is G_jᵀ P_j B_j on the rows of steps ≤ j, and g's block j is
    # B_jᵀ λ_j (B_j: G_j's own columns), so H costs O(n_u²·12) once instead of per step
    P = Qs[n - 1].copy()
    lam = qys[n - 1].copy()
    PA = np.zeros((12, 12))
    lam_new = np.zeros(12)
    for j in range(n - 1, -1, -1):
        if j < n - 1:
            # A = [[A₁₁, 0], [0, A₂₂]], A₁₁ (6×6) on (φ, w), A₂₂ = [[𝕀, Δt 𝕀], [0, 𝕀]] on (p, v)
            A = As[j + 1]
            for a_ in range(12):
                for b_ in range(6):
                    acc = 0.0
                    for c in range(6):
                        acc += P[a_, c] * A[c, b_]
                    PA[a_, b_] = acc
                for b_ in range(3):
                    PA[a_, 6 + b_] = P[a_, 6 + b_]
                    PA[a_, 9 + b_] = dt * P[a_, 6 + b_] + P[a_, 9 + b_]
            for b_ in range(12):
                for a_ in range(6):
                    acc = Qs[j, a_, b_]
                    for c in range(6):
                        acc += A[c, a_] * PA[c, b_]
                    P[a_, b_] = acc
                for a_ in range(3):
                    P[6 + a_, b_] = Qs[j, 6 + a_, b_] + PA[6 + a_, b_]
                    P[9 + a_, b_] = Qs[j, 9 + a_, b_] + dt * PA[6 + a_, b_] + PA[9 + a_, b_]
            for a_ in range(12):
                acc = qys[j, a_]
                for c in range(12):
                    acc += A[c, a_] * lam[c]
                lam_new[a_] = acc
            lam[:] = lam_new
        start, end = col_start[j], col_start[j + 1]
        for c2 in range(start, end):
            for a_ in range(12):
                acc = 0.0
                for b_ in range(12):
                    acc += P[a_, b_] * G[j, b_, c2]
                WG[a_, c2] = acc  # P_j B_j, column c2
            acc = 0.0
            for a_ in range(12):
                acc += G[j, a_, c2] * lam[a_]
            g[c2] = acc
            for c1 in range(c2 + 1):
                acc = 0.0
                for a_ in range(12):
                    acc += G[j, a_, c1] * WG[a_, c2]
                H[c1, c2] = acc
    for c1 in range(n_u):
        H[c1, c1] += r_diag[c1]
        g[c1] += r_lin[c1]
        for c2 in range(c1 + 1, n_u):
            H[c2, c1] = H[c1, c2]
    return H, g, G


@njit(cache=True)
def _warm_and_reference(
    last, contact, mass, gravity, frames, mu, fn_min, fn_max, f_pull, weight_reference
):
    """The warm start and u_d of :class:`~.nmpc.NMPC`, ``(N, n_legs, 3)`` each.

    Warm start: ``last`` shifted by one step (its last step repeated), entries that are zero
    replaced by the stance legs' share of the weight, then projected onto (14), (15) as
    :meth:`ForceLimits.project` does. ``last`` of another shape means no last plan.
    ``frames (N, n_legs, 3, 3)``, ``fn_min``, ``f_pull (N, n_legs)``: each contact point's.
    """
    n, n_legs = contact.shape
    F = np.zeros((n, n_legs, 3))
    F_d = np.zeros((n, n_legs, 3))
    have_last = last.shape[0] == n and last.shape[1] == n_legs
    n_pairs = 0
    for k in range(n):
        for i in range(n_legs):
            n_pairs += contact[k, i]
    for k in range(n):
        count = 0
        for i in range(n_legs):
            count += contact[k, i]
        count = max(count, 1)
        src = min(k + 1, n - 1)
        for i in range(n_legs):
            fresh = True
            if have_last:
                for j in range(3):
                    F[k, i, j] = last[src, i, j]
                    if F[k, i, j] != 0.0:
                        fresh = False
            if fresh:
                for j in range(3):
                    F[k, i, j] = -mass * gravity[j] / count
            if weight_reference and contact[k, i]:
                for j in range(3):
                    F_d[k, i, j] = -mass * gravity[j] * n / n_pairs
            if not contact[k, i]:  # (15)
                for j in range(3):
                    F[k, i, j] = 0.0
                continue
            # (14): clip f_n, then each f_t to the pyramid, in the surface frame
            fx, fy, fz = F[k, i, 0], F[k, i, 1], F[k, i, 2]
            frame = frames[k, i]
            t1 = fx * frame[0, 0] + fy * frame[1, 0] + fz * frame[2, 0]
            t2 = fx * frame[0, 1] + fy * frame[1, 1] + fz * frame[2, 1]
            fn = fx * frame[0, 2] + fy * frame[1, 2] + fz * frame[2, 2]
            fn = min(max(fn, fn_min[k, i]), fn_max)
            cap = mu * (fn + f_pull[k, i])
            t1 = min(max(t1, -cap), cap)
            t2 = min(max(t2, -cap), cap)
            for j in range(3):
                F[k, i, j] = t1 * frame[j, 0] + t2 * frame[j, 1] + fn * frame[j, 2]
    return F, F_d


@njit(cache=True)
def _is_rotation(R, tol):
    """``max |RᵀR − I| <= tol`` and ``det R > 0``."""
    for a in range(3):
        for b in range(3):
            dot = R[0, a] * R[0, b] + R[1, a] * R[1, b] + R[2, a] * R[2, b]
            if abs(dot - (1.0 if a == b else 0.0)) > tol:
                return False
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return det > 0.0


@njit(cache=True)
def _all_finite(R, w, p, v, lever, footholds, Rd, wd, pd, vd):
    """True when every entry of the state and the problem is finite."""
    for a in (R.ravel(), w, p, v, lever.ravel(), footholds.ravel(), Rd.ravel(), wd.ravel(),
              pd.ravel(), vd.ravel()):  # fmt: skip
        for x in a:
            if not np.isfinite(x):
                return False
    return True


# -- DAQP's C API, called from compiled code ----------------------------------------------
# The DAQP Python extension exports its C functions; declared as numba external functions
# (pointers passed as integers) they are callable from nopython code and cache to disk.
# The struct layouts below are those of daqp 0.11 (csrc/include/types.h and api.h of its
# sdist); ``tests/test_nmpc_numba.py`` checks the compiled QP against ``daqp.solve``.
#   DAQPProblem  {int n, m, ms; double *H, *f, *A, *bupper, *blower; int *sense;
#                 int *break_points; int nh, problem_type}                    80 bytes
#   DAQPResult   {double *x, *lam; double fval, soft_slack; int exitflag, iter, nodes;
#                 double solve_time, setup_time}                              64 bytes
#   DAQPSettings 136 bytes, filled by daqp_default_settings, primal_tol first
def _load_daqp():
    import daqp
    import llvmlite.binding as llvm
    from numba import types

    llvm.load_library_permanently(daqp.__file__)
    quadprog = types.ExternalFunction(
        "daqp_quadprog", types.void(types.intp, types.intp, types.intp)
    )
    defaults = types.ExternalFunction("daqp_default_settings", types.void(types.intp))
    return quadprog, defaults


_daqp_quadprog, _daqp_default_settings = _load_daqp()


def _daqp_layout_known() -> bool:
    """True for the DAQP version whose struct layouts are written above (0.11.x)."""
    from importlib.metadata import version

    return version("daqp").split(".")[:2] == ["0", "11"]


DAQP_C_API = _daqp_layout_known()
"""Whether the compiled call may use DAQP's C API; otherwise DAQP is called from Python."""


@njit(cache=True)
def daqp_settings(primal_tol):
    """A DAQPSettings buffer with DAQP's defaults and ``primal_tol``."""
    buf = np.zeros(32)  # 256 bytes, more than the struct's 136
    _daqp_default_settings(buf.ctypes.data)
    buf[0] = primal_tol
    return buf


@njit(cache=True)
def daqp_solve_duals(H, f, A, bupper, blower, sense, settings):
    """``min ½xᵀHx + fᵀx s.t. blower ≤ A x ≤ bupper`` by DAQP's C ``daqp_quadprog``.

    ``H (n, n)``, ``A (m, n)`` C-contiguous; ``sense (m,)`` DAQP's row flags (5: an
    equality; 1: start with the upper bound active, 3: the lower). Returns ``(x, lam,
    exitflag, iterations)``, ``lam (m,)`` the duals: > 0 where the upper bound is active,
    < 0 where the lower is.
    """
    n = H.shape[0]
    m = A.shape[0]
    x = np.zeros(n)
    lam = np.zeros(max(m, 1))
    prob = np.zeros(10, np.int64)
    p32 = prob.view(np.int32)
    p32[0] = n
    p32[1] = m
    p32[2] = 0  # no simple bounds: every row is in A
    prob[2] = H.ctypes.data
    prob[3] = f.ctypes.data
    prob[4] = A.ctypes.data
    prob[5] = bupper.ctypes.data
    prob[6] = blower.ctypes.data
    prob[7] = sense.ctypes.data
    res = np.zeros(8, np.int64)
    res[0] = x.ctypes.data
    res[1] = lam.ctypes.data
    _daqp_quadprog(res.ctypes.data, prob.ctypes.data, settings.ctypes.data)
    r32 = res.view(np.int32)
    return x, lam[:m], r32[8], r32[9]


@njit(cache=True)
def daqp_solve(H, f, A, bupper, blower, sense, settings):
    """:func:`daqp_solve_duals` without the duals: ``(x, exitflag, iterations)``."""
    x, _, flag, iterations = daqp_solve_duals(H, f, A, bupper, blower, sense, settings)
    return x, flag, iterations


@njit(cache=True, inline="always")
def _start_active(sense, lam):
    """DAQP's warm start (its ``daqp_dual_init_active``): the rows active at ``lam`` start
    active in ``sense``, the others inactive; equalities (flag 5) stay as they are."""
    for j in range(sense.shape[0]):
        if sense[j] & 4:
            continue
        if lam[j] > 1e-12:
            sense[j] = 1
        elif lam[j] < -1e-12:
            sense[j] = 3
        else:
            sense[j] = 0


# status codes of _gauss_newton
_CONVERGED, _MAX_ITER, _STALLED, _QP_FAILED = 0, 1, 2, 3


@njit(cache=True)
def _gauss_newton(
    R0,
    w0,
    p0,
    v0,
    F,
    F_d,
    lever,
    Rd,
    wd,
    pd,
    vd,
    mass,
    inertia,
    inertia_inv,
    gravity,
    dt,
    q,
    r_axis,
    stance_k,
    stance_i,
    col_start,
    C,
    lo,
    hi,
    r_diag,
    max_iterations,
    tolerance,
    armijo,
    backtrack,
    max_backtracks,
    settings,
    warm_qp,
):
    """Algorithm 1 from the warm start ``F``, in one compiled call (the NMPC's loop).

    ``warm_qp``: each Gauss-Newton iteration's QP starts from the previous one's active set
    (DAQP's warm start; the first QP of a solve starts cold).

    Returns ``(F, R, w, p, v, cost, iterations, status, exitflag, qp_iterations, fallback)``.
    """
    warm = F.copy()
    R, w, p, v, h, cost = _evaluate(
        R0,
        w0,
        p0,
        v0,
        F,
        lever,
        mass,
        inertia,
        inertia_inv,
        gravity,
        dt,
        Rd,
        wd,
        pd,
        vd,
        q,
        F_d,
        r_axis,
    )
    n_f = stance_k.shape[0]
    n_u = 3 * n_f
    m = C.shape[0]
    sense = np.zeros(m, np.int32)
    for j in range(m):
        if lo[j] == hi[j]:
            sense[j] = 5
    U = np.empty(n_u)
    U_d = np.empty(n_u)
    for f in range(n_f):
        for j in range(3):
            U_d[3 * f + j] = F_d[stance_k[f], stance_i[f], j]
    qp_iters = np.zeros(max_iterations, np.int64)
    status = _MAX_ITER
    exitflag = 1
    iterations = 0
    fallback = False
    for it in range(max_iterations):
        iterations = it + 1
        if n_u == 0:
            status = _CONVERGED
            break
        for f in range(n_f):
            for j in range(3):
                U[3 * f + j] = F[stance_k[f], stance_i[f], j]
        r_lin = r_diag * (U - U_d)
        H, g, G = _condense(
            R,
            w,
            F,
            lever,
            h,
            wd,
            q,
            mass,
            inertia,
            inertia_inv,
            dt,
            stance_k,
            stance_i,
            col_start,
            r_diag,
            r_lin,
        )
        CU = C @ U
        dU, lam, flag, qit = daqp_solve_duals(H, g, C, hi - CU, lo - CU, sense, settings)
        qp_iters[it] = qit
        ok = flag >= 1
        if ok and warm_qp:  # the next iteration's QP starts from this one's active set
            _start_active(sense, lam)
        for j in range(n_u):
            if not np.isfinite(dU[j]):
                ok = False
        if not ok:
            status = _QP_FAILED
            exitflag = flag
            if it == 0:
                F = warm
                R, w, p, v, h, cost = _evaluate(
                    R0,
                    w0,
                    p0,
                    v0,
                    F,
                    lever,
                    mass,
                    inertia,
                    inertia_inv,
                    gravity,
                    dt,
                    Rd,
                    wd,
                    pd,
                    vd,
                    q,
                    F_d,
                    r_axis,
                )
                fallback = True
            break
        slope = 0.0
        for j in range(n_u):
            slope += g[j] * dU[j]
        if slope >= 0.0:
            status = _CONVERGED
            break
        dF = np.zeros_like(F)
        for f in range(n_f):
            for j in range(3):
                dF[stance_k[f], stance_i[f], j] = dU[3 * f + j]
        t = 1.0
        accepted = False
        for _ in range(max_backtracks + 1):
            F_try = F + t * dF
            R_t, w_t, p_t, v_t, h_t, cost_t = _evaluate(
                R0,
                w0,
                p0,
                v0,
                F_try,
                lever,
                mass,
                inertia,
                inertia_inv,
                gravity,
                dt,
                Rd,
                wd,
                pd,
                vd,
                q,
                F_d,
                r_axis,
            )
            if cost_t <= cost + armijo * t * slope:
                accepted = True
                break
            t *= backtrack
        if not accepted:
            status = _STALLED
            break
        F, R, w, p, v, h, cost = F_try, R_t, w_t, p_t, v_t, h_t, cost_t
        if t * np.sqrt(np.sum(dU * dU)) <= tolerance:
            status = _CONVERGED
            break
    return F, R, w, p, v, cost, iterations, status, exitflag, qp_iters[:iterations], fallback


class NumbaNMPC(NMPC):
    """The NMPC with compiled kernels; the same settings, workspace and results as :class:`NMPC`.

    Only the condensed formulation is compiled (the default and the fastest): a config with
    ``formulation="sparse"`` is refused.
    """

    name = "nmpc_numba"

    def __init__(self, robot, config: NMPCConfig | None = None, backend=None):
        super().__init__(robot, config, backend)
        if self.config.formulation != "condensed":
            raise ValueError(
                f"nmpc_numba compiles the condensed formulation only, got "
                f"{self.config.formulation!r}; use controller='nmpc' for 'sparse'"
            )
        self._daqp_settings = daqp_settings(getattr(self.workspace.backend, "_tol", 1e-7))
        self.warm_qp = True
        """Each Gauss-Newton iteration's QP starts from the previous one's active set (False:
        every QP starts cold). A setting of the solver, not episode state."""
        self._inertia = np.ascontiguousarray(self.model.inertia, dtype=float)
        self._inertia_inv = np.ascontiguousarray(self.model.inertia_inv, dtype=float)
        self._gravity = np.ascontiguousarray(self.model.gravity, dtype=float)

    def _layout(self, contact: np.ndarray, limits):
        """The numpy NMPC's layout, with what the compiled call reads added once."""
        lay = super()._layout(contact, limits)
        if getattr(lay, "col_start", None) is None:
            lay.col_start = np.array([sl.start for sl in lay.cols] + [lay.n_u], dtype=np.int64)
            shape = contact.shape  # the limits of every (k, i), as the kernel reads them
            lay.points = tuple(
                np.ascontiguousarray(np.broadcast_to(a, s), dtype=float)
                for a, s in (
                    (limits.frame, shape + (3, 3)),
                    (limits.fn_min, shape),
                    (limits.f_pull, shape),
                )
            )
        return lay

    def _solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        if DAQP_C_API and isinstance(self.workspace.backend, qpmod.DAQPBackend):
            return self._solve_compiled(state, problem)
        # another back-end object (OSQP, a test's), or a DAQP whose C layout is not known:
        # the numpy reference's loop, which calls the back-end from Python
        return super()._solve(state, problem)

    def _solve_compiled(self, state: BodyState, problem: MPCProblem) -> Solution:
        """The whole of Algorithm 1 in one compiled call, DAQP's C inside."""
        t_start = time.perf_counter()
        f64 = np.ascontiguousarray
        ref = problem.reference
        R0, w0, p0, v0 = (f64(x, dtype=float) for x in (state.R, state.w, state.p, state.v))
        contact = problem.contact
        if (
            contact.shape != (self.config.horizon, self.robot.n_legs)
            or R0.shape != (3, 3)
            or not (w0.shape == p0.shape == v0.shape == (3,))
            or not _all_finite(
                R0, w0, p0, v0, problem.lever, problem.footholds, ref.R, ref.w, ref.p, ref.v
            )
            or not _is_rotation(R0, ROTATION_TOL)
        ):
            state.check_finite()  # the checks that name the field, then raise
            problem.validate(self.robot.n_legs, self.config.horizon)
        cfg = self.config
        lim = problem.limits
        lay = self._layout(contact, lim)
        col_start, points = lay.col_start, lay.points
        last = self.workspace.last
        F0, F_d = _warm_and_reference(
            _NO_PLAN if last is None else last,
            contact,
            self.robot.mass,
            self._gravity,
            points[0],
            lim.mu,
            points[1],
            lim.fn_max,
            points[2],
            cfg.force_reference == "weight",
        )
        F, R, w, p, v, cost, iterations, code, exitflag, qp_iters, fallback = _gauss_newton(
            R0,
            w0,
            p0,
            v0,
            F0,
            F_d,
            problem.lever,
            ref.R,
            ref.w,
            ref.p,
            ref.v,
            self.robot.mass,
            self._inertia,
            self._inertia_inv,
            self._gravity,
            self.model.dt,
            self._q,
            self._r,
            lay.stance_k,
            lay.stance_i,
            col_start,
            lay.C,
            lay.lo,
            lay.hi,
            lay.r_diag,
            cfg.max_iterations,
            cfg.tolerance,
            cfg.armijo,
            cfg.backtrack,
            cfg.max_backtracks,
            self._daqp_settings,
            self.warm_qp,
        )
        status = ("converged", "max_iterations", "line_search_stalled", "qp_failed")[code]
        if code == _QP_FAILED:
            why = "" if exitflag < 1 else ", non-finite solution"
            status = f"qp_failed (daqp exitflag {exitflag}{why})"
        traj = (R, w, p, v)
        if not (math.isfinite(cost) and np.isfinite(F).all()):
            F = F0
            traj, _, cost = self._evaluate(state, F, F_d, problem)
            traj = (traj.R, traj.w, traj.p, traj.v)
            fallback = True
            status = f"nonfinite_fallback ({status})"
        self.workspace.last = F.copy()
        return Solution(
            u0=F[0].copy(),
            forces=F,
            states=Trajectory(*traj),
            iterations=int(iterations),
            status=status,
            cost=float(cost),
            qp_ms=float("nan"),  # inside the compiled call, not timed separately
            total_ms=1e3 * (time.perf_counter() - t_start),
            fallback=bool(fallback),
            qp_iterations=qp_iters.tolist(),
            controller=self.name,
        )

    def solve(self, state: BodyState, problem: MPCProblem) -> Solution:
        """Solve as :meth:`NMPC.solve` does, with the compiled kernels."""
        with one_blas_thread:
            return self._solve(state, problem)


register_controller(NumbaNMPC.name, NumbaNMPC, NMPCConfig)
