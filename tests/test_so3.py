import numpy as np
import pytest

from so3loco.controller import so3


def _random_rotvecs(rng, n, max_angle=np.pi):
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * rng.uniform(0, max_angle, (n, 1))


def test_hat_vee_roundtrip_and_cross():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 3))
    np.testing.assert_allclose(so3.hat(a) @ b, np.cross(a, b), rtol=0, atol=1e-15)
    np.testing.assert_allclose(so3.vee(so3.hat(a)), a, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "scale", [0.0, 1e-12, 1e-7, 1e-5, 1e-3, 0.5, 2.0, np.pi - 1e-3, np.pi - 1e-9]
)
def test_exp_log_roundtrip(scale):
    rng = np.random.default_rng(1)
    axis = rng.normal(size=(20, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    phi = axis * scale
    R = so3.exp(phi)
    np.testing.assert_allclose(
        np.swapaxes(R, 1, 2) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, rtol=0, atol=1e-14)
    back = so3.log(R)
    np.testing.assert_allclose(so3.exp(back), R, rtol=0, atol=1e-12)
    if scale < np.pi - 1e-6:
        np.testing.assert_allclose(back, phi, rtol=0, atol=1e-12)


def test_log_at_exactly_pi_gives_angle_pi():
    for axis in np.eye(3):
        R = so3.exp(np.pi * axis)
        phi = so3.log(R)
        assert np.isclose(np.linalg.norm(phi), np.pi, atol=1e-12)
        np.testing.assert_allclose(so3.exp(phi), R, rtol=0, atol=2e-15)


@pytest.mark.parametrize("scale", [0.0, 1e-6, 1e-3, 0.7, 2.5, np.pi - 1e-4])
def test_right_jacobian_matches_finite_differences(scale):
    rng = np.random.default_rng(2)
    for phi in _random_rotvecs(rng, 5) / np.pi * max(scale, 1e-300):
        if scale == 0.0:
            phi = np.zeros(3)
        Jr = so3.right_jacobian(phi)
        eps = 1e-6
        fd = np.zeros((3, 3))
        base = so3.exp(phi)
        for j in range(3):
            d = np.zeros(3)
            d[j] = eps
            plus = so3.log(base.T @ so3.exp(phi + d))
            minus = so3.log(base.T @ so3.exp(phi - d))
            fd[:, j] = (plus - minus) / (2 * eps)
        assert np.linalg.norm(fd - Jr) / np.linalg.norm(Jr) < 1e-6


@pytest.mark.parametrize("scale", [0.0, 1e-6, 1e-3, 0.7, 2.5, np.pi - 1e-3, np.pi])
def test_right_jacobian_inverse_is_inverse_and_finite(scale):
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    phi = axis / np.linalg.norm(axis) * scale
    Jri = so3.right_jacobian_inverse(phi)
    assert np.all(np.isfinite(Jri))
    np.testing.assert_allclose(Jri @ so3.right_jacobian(phi), np.eye(3), rtol=0, atol=1e-10)


def test_batched_matches_single():
    rng = np.random.default_rng(4)
    phis = _random_rotvecs(rng, 7)
    R = so3.exp(phis)
    for i, phi in enumerate(phis):
        np.testing.assert_allclose(so3.exp(phi), R[i], rtol=0, atol=1e-15)
        np.testing.assert_allclose(so3.right_jacobian(phi), so3.right_jacobian(phis)[i])


@pytest.mark.parametrize("scale", [0.0, 1e-6, 0.3, 3.0])
def test_fused_exp_and_right_jacobian(scale):
    rng = np.random.default_rng(5)
    phis = _random_rotvecs(rng, 6) / np.pi * scale
    E, Jr = so3.exp_and_right_jacobian(phis)
    np.testing.assert_allclose(E, so3.exp(phis), rtol=0, atol=1e-15)
    np.testing.assert_allclose(Jr, so3.right_jacobian(phis), rtol=0, atol=1e-15)


@pytest.mark.parametrize("scale", [5e-5, 9e-5])
def test_small_angle_series_are_exact_just_below_the_switch(scale):
    """Below θ = 1e-4 the series forms are used; their products are I to 1e-18 there."""
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    phi = axis / np.linalg.norm(axis) * scale
    Jri = so3.right_jacobian_inverse(phi)
    np.testing.assert_allclose(Jri @ so3.right_jacobian(phi), np.eye(3), rtol=0, atol=1e-18)


def test_the_identity_and_zero_vector_raise_no_floating_point_error():
    """The closed forms divide by θ: at θ = 0 every map takes its series and divides by 1."""
    with np.errstate(all="raise"):
        for f, x in (
            (so3.exp, np.zeros(3)),
            (so3.log, np.eye(3)),
            (so3.right_jacobian, np.zeros(3)),
            (so3.right_jacobian_inverse, np.zeros(3)),
            (so3.exp_and_right_jacobian, np.zeros(3)),
        ):
            f(x)
            f(np.stack([x, x]))


@pytest.mark.parametrize(
    "angle",
    [0.0, 1e-9, 0.9e-4, 1.1e-4, 0.01, 0.05, 0.2, 0.5, 2.0, 2.99, 3.01, np.pi - 1e-7, np.pi],
)
def test_exp_and_log_against_scipy_rotations(angle):
    """An oracle the package does not share: scipy's rotation vectors, on every branch of
    Exp and Log (the series below 1e-4 rad, the closed forms, the near-π axis)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(int(angle * 1e3))
    for _ in range(20):
        axis = rng.normal(size=3)
        phi = angle * axis / np.linalg.norm(axis)
        R = Rotation.from_rotvec(phi).as_matrix()
        np.testing.assert_allclose(so3.exp(phi), R, rtol=0, atol=2e-15)
        back = so3.log(R)
        if angle < np.pi - 1e-6:  # at π the axis' sign is a choice
            np.testing.assert_allclose(back, phi, rtol=0, atol=1e-9)
        np.testing.assert_allclose(Rotation.from_rotvec(back).as_matrix(), R, atol=1e-9)
