"""The batch-wide kernels of the step path against the NumPy/LAPACK operations they replace."""

from __future__ import annotations

import numpy as np
import pytest

from mrenvs.core.geometry import pairwise_squared_distance_planes
from mrenvs.core.linalg import reduce_short_axis, stack_last
from mrenvs.core.trig import cos_sin
from mrenvs.network.graphs import DisagreementOperator, SwitchingGraph, chain_graph
from mrenvs.network.quantizers import HysteresisQuantizer, LogBuckets
from mrenvs.robots import DynamicUnicycle
from mrenvs.robots.arm import PlanarArm, two_link_arm

RNG = np.random.default_rng(7)


@pytest.mark.parametrize("ufunc, reduce", [(np.maximum, np.max), (np.minimum, np.min),
                                           (np.logical_or, np.any), (np.logical_and, np.all)])
@pytest.mark.parametrize("axis", [1, -1, (1, 2)])
@pytest.mark.parametrize("rows", [1, 2, 400])  # NumPy's reduction up to SMALL_REDUCTION rows, the loop above
def test_reduce_short_axis_equals_numpy(ufunc, reduce, axis, rows):
    x = RNG.normal(size=(rows, 6, 3))
    if ufunc in (np.logical_or, np.logical_and):
        x = x > 0.8
    np.testing.assert_array_equal(reduce_short_axis(ufunc, x, axis), reduce(x, axis=axis))


def test_reduce_short_axis_sum_is_row_independent():
    x = RNG.normal(size=(64, 6, 2))
    total = reduce_short_axis(np.add, x, (1, 2))
    np.testing.assert_allclose(total, x.sum(axis=(1, 2)), rtol=0, atol=1e-13)
    # a row gives the same bits alone as inside any batch
    assert all(reduce_short_axis(np.add, x[i:i + 1], (1, 2))[0] == total[i] for i in range(64))


def test_squared_pair_distance_planes():
    p = RNG.normal(size=(5, 7, 2))
    d2 = pairwise_squared_distance_planes(p)                  # (K, K, E)
    ref = np.transpose(((p[:, :, None] - p[:, None]) ** 2).sum(-1), (1, 2, 0))
    off = ~np.eye(7, dtype=bool)
    np.testing.assert_allclose(d2[off], ref[off], rtol=1e-14)
    assert np.all(np.isinf(d2[~off])) and np.array_equal(d2, np.swapaxes(d2, 0, 1))
    # the root of the smallest square is the smallest distance, bit for bit
    dist = np.where(off[..., None], np.sqrt(ref), np.inf)
    np.testing.assert_array_equal(np.sqrt(d2.min(1)), dist.min(1))


def test_disagreement_operator_is_the_graph_laplacian():
    a = (RNG.random((4, 5, 5)) > 0.5) * RNG.random((4, 5, 5))
    b = (RNG.random((4, 5)) > 0.5) * 1.0
    x, x0 = RNG.normal(size=(4, 5, 2)), RNG.normal(size=(4, 2))
    h = (a.sum(-1) + b)[..., None] * np.eye(5) - a       # H = L + B
    ref = h @ x - b[..., None] * x0[:, None, :]
    np.testing.assert_allclose(DisagreementOperator(a, b)(x, x0), ref, atol=1e-14)


@pytest.mark.parametrize("lockstep", [True, False])
def test_indexed_disagreement_equals_per_env_graphs(lockstep):
    star = ((np.zeros((4, 4)), np.ones(4)))
    ring = (np.roll(np.eye(4), 1, axis=1), np.array([1.0, 0, 0, 0]))
    network = SwitchingGraph([chain_graph(4), star, ring], period=1.0)
    t = np.full(50, 1.5) if lockstep else RNG.uniform(0, 6, 50)
    a, b = network.at(t)
    x, x0 = RNG.normal(size=(50, 4, 3)), RNG.normal(size=(50, 3))
    by_edges = network.disagreement_at(t)(x, x0)
    np.testing.assert_array_equal(by_edges, DisagreementOperator(a, b)(x, x0))   # bit for bit
    # and a row does not depend on the batch it is in
    np.testing.assert_array_equal(network.disagreement_at(t[3:4])(x[3:4], x0[3:4])[0], by_edges[3])


def test_cos_sin_from_one_tangent():
    x = np.concatenate([RNG.uniform(-1e6, 1e6, 20000), RNG.uniform(-4, 4, 20000),
                        np.pi * np.arange(-8, 9) / 4, [0.0, 1e-300, -0.0]])
    cos, sin = cos_sin(x)
    np.testing.assert_allclose(cos, np.cos(x), rtol=0, atol=3e-16)
    np.testing.assert_allclose(sin, np.sin(x), rtol=0, atol=3e-16)
    with np.errstate(invalid="ignore"):
        assert np.isnan(cos_sin(np.array([np.inf, -np.inf, np.nan]))).all()


@pytest.mark.parametrize("delta, eps", [(0.8, 0.1), (0.5, 1e-3), (0.95, 2.0)])
def test_log_buckets_equal_binary_search(delta, eps):
    quantizer = HysteresisQuantizer((1,), delta, eps)
    for table in (quantizer.up, quantizer.down):
        x = np.concatenate([RNG.uniform(0, 3000, 20000), np.exp(RNG.uniform(-15, 25, 20000)), table,
                            np.nextafter(table, 0), np.nextafter(table, np.inf),
                            [0.0, 5e-324, 1e300, np.inf]])
        search = LogBuckets(table)
        np.testing.assert_array_equal(search(x), np.searchsorted(table, x, side="left"))
        with_nan = np.array([np.nan, 1.0])  # NaN sorts above every threshold
        np.testing.assert_array_equal(search(with_nan), np.searchsorted(table, with_nan))


def _solve_reference(arm: PlanarArm, q, dq, tau):
    """M^-1 (tau - C(q, q') q' - F q' - G) with the Christoffel C and a LAPACK solve."""
    bias = (arm.coriolis(q, dq) @ dq[..., None])[..., 0] + arm.fd * dq + arm.gravity_torque(q)
    return np.linalg.solve(arm.mass_matrix(q), (tau - bias)[..., None])[..., 0]


@pytest.mark.parametrize("n", [3, 4])
@pytest.mark.parametrize("gravity", [True, False])  # absolute or relative-angle trigonometry
def test_forward_dynamics_on_planes(n, gravity):
    arm = PlanarArm(inertia=RNG.uniform(0.7, 2.0, n), coupling=np.triu(RNG.uniform(0.1, 0.4, (n, n)), 1),
                    link_lengths=RNG.uniform(0.5, 1.0, n),
                    gravity=RNG.uniform(0.2, 1.0, n) if gravity else np.zeros(n),
                    friction=RNG.uniform(0.1, 0.3, n) if gravity else np.zeros(n))
    q, dq, tau = (RNG.uniform(-3, 3, (40, 3, n)) for _ in range(3))
    np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau), _solve_reference(arm, q, dq, tau),
                               rtol=1e-10, atol=1e-10)
    state = np.concatenate([q, dq], -1)
    np.testing.assert_array_equal(arm.derivative(state, tau)[..., n:], arm.forward_dynamics(q, dq, tau))


def test_two_link_forward_dynamics_closed_form():
    arm = two_link_arm()
    q, dq = RNG.uniform(-3, 3, (40, 4, 2)), RNG.uniform(-3, 3, (40, 4, 2))
    tau = RNG.uniform(-50, 50, (40, 4, 2))
    np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau), _solve_reference(arm, q, dq, tau),
                               rtol=1e-10, atol=1e-10)


def test_stack_last_equals_np_stack():
    columns = [RNG.normal(size=37) for _ in range(5)]
    out = stack_last(columns)
    np.testing.assert_array_equal(out, np.stack(columns, axis=-1))
    assert out.flags.c_contiguous


@pytest.mark.parametrize("radius", [None, 0.15])
def test_wheel_drive_terms_held_over_a_period(radius):
    robot = DynamicUnicycle()
    state, torque = RNG.normal(size=(9, 5)), RNG.uniform(-50, 50, (9, 2))
    radius = None if radius is None else np.full(9, radius)
    np.testing.assert_array_equal(robot.derivative(state, None, radius, robot.drive(torque, radius)),
                                  robot.derivative(state, torque, radius))
