"""The shared robot models against the papers' closed forms and Lagrangian identities.

The arm's tuned methods (closed forms for two links, the plane-wise Cholesky solve, the
Coriolis vector without ``C``, the trigonometry from one tangent) are checked against
the textbook Euler-Lagrange forms beside them in ``mrenvs/robots/arm.py``
(``reference_*``), on random arms and batches of several shapes, a single arm included;
those in turn against the link-Jacobian form of a physical serial arm. Tolerances are a
few units of rounding of the entries: 1e-14 absolute for matrices and torques of order 1,
1e-13 for ``C q'`` (velocities up to 3 rad/s, squared), 1e-12 for the inverse dynamics
(torques up to ~100); the forward dynamics, a linear solve, at 1e-10.
"""

import numpy as np
import pytest

from mrenvs.robots import Unicycle
from mrenvs.robots.arm import (
    PlanarArm,
    null_space_projector,
    pseudo_inverse,
    reference_coriolis,
    reference_forward_dynamics,
    reference_forward_kinematics,
    reference_gravity_torque,
    reference_jacobian,
    reference_jacobian_dot,
    reference_link_angles,
    reference_mass_matrix,
    reference_mass_matrix_gradient,
    two_link_arm,
)

RNG = np.random.default_rng(11)
#: leading shapes of the joint arrays: one arm, a team, a batch of teams
LEADS = [(), (1, 1), (4, 3), (64, 2)]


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


def _random_arm(n: int, gravity: bool = True) -> PlanarArm:
    return PlanarArm(inertia=RNG.uniform(0.7, 2.0, n), coupling=np.triu(RNG.uniform(0.1, 0.4, (n, n)), 1),
                     link_lengths=RNG.uniform(0.5, 1.0, n),
                     gravity=RNG.uniform(0.2, 1.0, n) if gravity else None,
                     friction=RNG.uniform(0.1, 0.3, n) if gravity else None,
                     base=RNG.normal(size=2))


ARMS = {"two_link_eq53": two_link_arm, "one_link": lambda: _random_arm(1),
        "three_links": lambda: _random_arm(3), "three_links_horizontal": lambda: _random_arm(3, False),
        "four_links": lambda: _random_arm(4)}


def _joints(arm: PlanarArm, lead: tuple[int, ...], k: int = 3):
    return [RNG.uniform(-3, 3, lead + (arm.n,)) for _ in range(k)]


@pytest.mark.parametrize("lead", LEADS, ids=str)
@pytest.mark.parametrize("make", ARMS.values(), ids=ARMS.keys())
def test_arm_model_equals_the_euler_lagrange_reference(make, lead):
    arm = make()
    q, dq, tau = _joints(arm, lead)
    tau *= 20.0
    np.testing.assert_array_equal(arm._phi(q), reference_link_angles(q))      # the additions of cumsum
    np.testing.assert_allclose(arm.mass_matrix(q), reference_mass_matrix(arm, q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(arm.mass_matrix_gradient(q), reference_mass_matrix_gradient(arm, q),
                               rtol=0, atol=1e-14)
    c = reference_coriolis(arm, q, dq)
    np.testing.assert_allclose(arm.coriolis(q, dq), c, rtol=0, atol=1e-14)
    np.testing.assert_allclose(arm.coriolis_vector(q, dq), (c @ dq[..., None])[..., 0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(arm.gravity_torque(q), reference_gravity_torque(arm, q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau), reference_forward_dynamics(arm, q, dq, tau),
                               rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("lead", LEADS, ids=str)
@pytest.mark.parametrize("make", ARMS.values(), ids=ARMS.keys())
def test_arm_kinematics_equal_the_reference(make, lead):
    arm = make()
    q, dq = _joints(arm, lead, 2)
    np.testing.assert_allclose(arm.forward_kinematics(q), reference_forward_kinematics(arm, q),
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(arm.joint_positions(q)[..., -1, :], reference_forward_kinematics(arm, q),
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(arm.jacobian(q), reference_jacobian(arm, q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(arm.jacobian_dot(q, dq), reference_jacobian_dot(arm, q, dq),
                               rtol=0, atol=1e-14)


@pytest.mark.parametrize("make", ARMS.values(), ids=ARMS.keys())
def test_arm_rows_do_not_depend_on_the_batch(make):
    """The step path's forward dynamics gives a row the same bits alone as in a batch."""
    arm = make()
    q, dq, tau = _joints(arm, (33, 2))
    batch = arm.forward_dynamics(q, dq, tau)
    np.testing.assert_array_equal(arm.forward_dynamics(q[5:6], dq[5:6], tau[5:6]), batch[5:6])
    np.testing.assert_array_equal(arm.jacobian(q[5:6]), arm.jacobian(q)[5:6])


@pytest.mark.parametrize("make", ARMS.values(), ids=ARMS.keys())
def test_regressor_is_linear_in_the_parameters(make):
    """``Y(q, q', q'') theta = M q'' + C q' + F_d q' + G`` with the reference terms."""
    arm = make()
    q, dq, ddq = _joints(arm, (5, 2))
    inertial = reference_mass_matrix(arm, q) @ ddq[..., None] + reference_coriolis(arm, q, dq) @ dq[..., None]
    rhs = inertial[..., 0] + arm.fd * dq + reference_gravity_torque(arm, q)
    np.testing.assert_allclose(arm.regressor(q, dq, ddq) @ arm.parameters(), rhs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(arm.inverse_dynamics(q, dq, ddq), rhs, rtol=0, atol=1e-12)


def _serial_chain(masses, lengths, com, inertias, g=9.81):
    """The lumped chain parameters of a physical serial arm (link k: mass m_k, length l_k,
    centre of mass r_k from its joint, inertia I_k about it):
    ``a_k = I_k + m_k r_k^2 + l_k^2 sum_{j>k} m_j``, ``b_kl = l_k (m_l r_l + l_l sum_{j>l} m_j)``,
    ``c_k = m_k r_k + l_k sum_{j>k} m_j`` (the form of eq. 53 for two links)."""
    n = len(masses)
    outboard = np.array([masses[k + 1:].sum() for k in range(n)])
    a = inertias + masses * com**2 + lengths**2 * outboard
    b = np.zeros((n, n))
    for k in range(n):
        for l in range(k + 1, n):
            b[k, l] = lengths[k] * (masses[l] * com[l] + lengths[l] * outboard[l])
    return PlanarArm(a, b, lengths, gravity=masses * com + lengths * outboard, g=g)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_chain_model_is_the_textbook_serial_arm(n):
    """``M = sum_k m_k Jc_k^T Jc_k + I_k Jw_k^T Jw_k`` and ``G = sum_k m_k g Jc_k^T e_y`` with the
    link centre-of-mass Jacobians ``Jc_k`` and the angular ``Jw_k = [1..1 (k+1 ones), 0..0]``."""
    masses, lengths = RNG.uniform(0.5, 3.0, n), RNG.uniform(0.3, 1.2, n)
    com, inertias = lengths * RNG.uniform(0.2, 0.8, n), RNG.uniform(0.01, 0.3, n)
    arm = _serial_chain(masses, lengths, com, inertias)
    q = RNG.uniform(-3, 3, (6, n))
    phi = np.cumsum(q, -1)
    m, grav = np.zeros((6, n, n)), np.zeros((6, n))
    for k in range(n):
        jc = np.zeros((6, 2, n))          # d(centre of mass k)/dq
        for link in range(k + 1):
            arm_length = com[k] if link == k else lengths[link]
            for i in range(link + 1):
                jc[:, 0, i] -= arm_length * np.sin(phi[:, link])
                jc[:, 1, i] += arm_length * np.cos(phi[:, link])
        jw = (np.arange(n) <= k).astype(float)
        m += masses[k] * np.swapaxes(jc, 1, 2) @ jc + inertias[k] * np.outer(jw, jw)
        grav += masses[k] * arm.g * jc[:, 1, :]
    np.testing.assert_allclose(reference_mass_matrix(arm, q), m, rtol=0, atol=1e-13)
    np.testing.assert_allclose(arm.mass_matrix(q), m, rtol=0, atol=1e-13)
    np.testing.assert_allclose(arm.gravity_torque(q), grav, rtol=0, atol=1e-12)

