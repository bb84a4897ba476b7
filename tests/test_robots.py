"""The shared robot models against the papers' closed forms and Lagrangian identities."""

import numpy as np

from mrenvs.robots import Unicycle
from mrenvs.robots.arm import PlanarArm, null_space_projector, pseudo_inverse, two_link_arm


def _three_link():
    b = np.zeros((3, 3))
    b[0, 1], b[0, 2], b[1, 2] = 0.4, 0.1, 0.12
    return PlanarArm(np.array([1.0, 0.6, 0.3]), b, np.array([0.3, 0.2, 0.2]),
                     friction=np.array([0.1, 0.2, 0.3]))


def test_two_link_matches_eq53():
    arm = two_link_arm()
    q = np.array([0.3, -1.1])
    dq = np.array([0.7, -0.4])
    m = arm.mass_matrix(q)
    c2 = np.cos(q[1])
    np.testing.assert_allclose(m, [[2.01946875 + 1.0925 * c2, 0.65946875 + 0.54625 * c2],
                                   [0.65946875 + 0.54625 * c2, 0.65946875]])
    h = 0.54625 * np.sin(q[1])
    np.testing.assert_allclose(arm.coriolis(q, dq),
                               [[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]], atol=1e-15)
    np.testing.assert_allclose(arm.gravity_torque(q),
                               [15.9903 * np.cos(q[0]) + 5.3587125 * np.cos(q.sum()),
                                5.3587125 * np.cos(q.sum())])


def test_three_link_coriolis_is_christoffel():
    arm = _three_link()
    rng = np.random.default_rng(0)
    q, dq, v = rng.normal(size=(3, 5, 3))
    eps = 1e-6
    m_dot = (arm.mass_matrix(q + eps * dq) - arm.mass_matrix(q - eps * dq)) / (2 * eps)
    skew = m_dot - 2 * arm.coriolis(q, dq)
    np.testing.assert_allclose(skew, -np.swapaxes(skew, -1, -2), atol=1e-8)
    # C(q, x) y = C(q, y) x, used by the delayed-sync paper's eq. 11
    np.testing.assert_allclose(arm.coriolis(q, dq) @ v[..., None], arm.coriolis(q, v) @ dq[..., None])


def test_arm_kinematics():
    arm = _three_link()
    q = np.array([0.2, 0.5, -0.3])
    eps = 1e-6
    jac = np.stack([(arm.forward_kinematics(q + eps * e) - arm.forward_kinematics(q - eps * e))
                    / (2 * eps) for e in np.eye(3)], axis=-1)
    np.testing.assert_allclose(arm.jacobian(q), jac, atol=1e-9)
    jp = pseudo_inverse(arm.jacobian(q))
    np.testing.assert_allclose(arm.jacobian(q) @ jp, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(arm.jacobian(q) @ null_space_projector(arm.jacobian(q)), 0, atol=1e-12)
    np.testing.assert_allclose(arm.joint_positions(q)[-1], arm.forward_kinematics(q))


def test_arm_energy_balance_without_friction():
    """With no torque, friction or gravity the kinetic energy is conserved by RK4."""
    from mrenvs.core.integrator import integrate

    b = np.zeros((3, 3))
    b[0, 1], b[0, 2], b[1, 2] = 0.4, 0.1, 0.12
    arm = PlanarArm(np.array([1.0, 0.6, 0.3]), b, np.ones(3))
    x = {"s": np.array([[0.1, 0.4, -0.2, 1.0, -0.5, 0.3]])}

    def energy(s):
        q, dq = s[..., :3], s[..., 3:]
        return 0.5 * np.einsum("...i,...ij,...j", dq, arm.mass_matrix(q), dq)

    e0 = energy(x["s"])
    for _ in range(200):
        x = integrate(lambda t, y: {"s": arm.derivative(y["s"], np.zeros((1, 3)))}, 0.0, x, 0.01, 2)
    np.testing.assert_allclose(energy(x["s"]), e0, rtol=1e-6)


def test_unicycle_derivative():
    state = np.array([[1.0, 2.0, np.pi / 2]])
    d = Unicycle().derivative(state, np.array([[2.0, 0.5]]))
    np.testing.assert_allclose(d, [[0.0, 2.0, 0.5]], atol=1e-15)
