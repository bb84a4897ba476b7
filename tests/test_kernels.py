"""The batch-wide kernels of the step path against the plain forms they replace.

Every hand-tuned kernel has its textbook form beside it (``reference_*``); each test here
checks kernel == reference on random inputs of several batch shapes, a single env
included. Where a kernel claims bit-identical results the comparison is exact
(``assert_array_equal``); where it only reorders a floating-point sum the tolerance is a
few units of rounding of the terms summed (:func:`assert_equal_to_rounding`). Kernels
that claim rows independent of the batch size are also checked row by row against
single-row calls. The arm's methods are checked against its Euler-Lagrange reference forms
in tests/test_robots.py (the forward-dynamics tests here compare with a LAPACK solve).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from mrenvs.core.geometry import pairwise_squared_distance_planes, reference_pairwise_squared_distance
from mrenvs.core.linalg import (
    reduce_short_axis,
    reference_reduce_short_axis,
    reference_small_matvec,
    reference_stack_last,
    small_matvec,
    stack_last,
)
from mrenvs.core.trig import cos_sin, reference_cos_sin
from mrenvs.network.graphs import (
    DisagreementOperator,
    SwitchingGraph,
    chain_graph,
    disagreement,
    reference_disagreement,
)
from mrenvs.network.quantizers import HysteresisQuantizer, LogBuckets
from mrenvs.robots import DynamicUnicycle, Unicycle
from mrenvs.robots.arm import PlanarArm, two_link_arm

RNG = np.random.default_rng(7)
EPS = np.finfo(float).eps
#: batch sizes every kernel is checked at: a single env, a few, a large batch
BATCHES = (1, 3, 257)


def assert_equal_to_rounding(actual, desired, scale, ulps: float = 8.0):
    """``|actual - desired| <= ulps * eps * scale`` elementwise: equal up to the rounding of
    a reordered sum whose terms have magnitudes summing to ``scale``."""
    actual, desired = np.asarray(actual), np.asarray(desired)
    assert actual.shape == desired.shape, (actual.shape, desired.shape)
    bound = ulps * EPS * np.asarray(scale)
    excess = np.abs(actual - desired) - bound
    worst = np.max(excess / np.maximum(bound, 1e-300)) + 1
    assert np.all(excess <= 0), f"off by up to {worst:.2f}x the bound"


@pytest.mark.parametrize("ufunc, reduce", [(np.maximum, np.max), (np.minimum, np.min),
                                           (np.logical_or, np.any), (np.logical_and, np.all)])
@pytest.mark.parametrize("axis", [1, -1, (1, 2)])
@pytest.mark.parametrize("rows", [1, 2, 400])  # NumPy's reduction up to SMALL_REDUCTION rows, the loop above
def test_reduce_short_axis_equals_numpy(ufunc, reduce, axis, rows):
    x = RNG.normal(size=(rows, 6, 3))
    if ufunc in (np.logical_or, np.logical_and):
        x = x > 0.8
    np.testing.assert_array_equal(reduce_short_axis(ufunc, x, axis), reduce(x, axis=axis))
    np.testing.assert_array_equal(reduce_short_axis(ufunc, x, axis),
                                  reference_reduce_short_axis(ufunc, x, axis))


def test_reduce_short_axis_sum_is_row_independent():
    x = RNG.normal(size=(64, 6, 2))
    total = reduce_short_axis(np.add, x, (1, 2))
    np.testing.assert_allclose(total, x.sum(axis=(1, 2)), rtol=0, atol=1e-13)
    # a row gives the same bits alone as inside any batch
    assert all(reduce_short_axis(np.add, x[i:i + 1], (1, 2))[0] == total[i] for i in range(64))


@pytest.mark.parametrize("rows", BATCHES)
@pytest.mark.parametrize("axis", [1, -1, (1, 2)])
def test_reduce_short_axis_sum_is_the_index_order_sum(rows, axis):
    """Sums are ``((x_0 + x_1) + x_2) + ...`` bit for bit, and NumPy's sum to rounding."""
    x = RNG.normal(size=(rows, 5, 3)) * 10.0 ** RNG.integers(-3, 4, size=(rows, 5, 3))
    flat = x.reshape(rows, 15, 1)[:, :, 0] if isinstance(axis, tuple) else np.moveaxis(x, axis, 0)
    terms = list(flat.T) if isinstance(axis, tuple) else list(flat)
    total = reduce_short_axis(np.add, x, axis)
    np.testing.assert_array_equal(total, functools.reduce(np.add, terms))
    scale = reference_reduce_short_axis(np.add, np.abs(x), axis)
    assert_equal_to_rounding(total, reference_reduce_short_axis(np.add, x, axis), scale, ulps=16)


@pytest.mark.parametrize("envs", BATCHES)
@pytest.mark.parametrize("robots", [2, 6])
def test_squared_pair_distance_planes_equal_the_plain_form(envs, robots):
    """Same floats as ``||p_i - p_j||^2`` on a strided difference, batch axis moved last."""
    p = RNG.normal(size=(envs, robots, 2)) * 10.0 ** RNG.integers(-2, 3, size=(envs, 1, 1))
    d2 = pairwise_squared_distance_planes(p)
    np.testing.assert_array_equal(d2, np.transpose(reference_pairwise_squared_distance(p), (1, 2, 0)))
    np.testing.assert_array_equal(pairwise_squared_distance_planes(p[-1:])[..., 0], d2[..., -1])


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


def _random_graph(envs: int, n: int):
    a = (RNG.random((envs, n, n)) > 0.4) * RNG.uniform(0.1, 2.0, (envs, n, n))
    a[:, np.arange(n), np.arange(n)] = 0.0
    b = (RNG.random((envs, n)) > 0.5) * RNG.uniform(0.1, 2.0, (envs, n))
    return a, b


@pytest.mark.parametrize("envs", BATCHES)
@pytest.mark.parametrize("n, d", [(1, 1), (4, 2), (6, 3)])
def test_disagreement_operator_equals_the_plain_form(envs, n, d):
    """``(d_i + b_i) x_i - b_i x0 - sum_j a_ij x_j`` against ``sum_j a_ij (x_i - x_j) + b_i (x_i - x0)``:
    equal to the rounding of the ``n + 2`` terms, and each row independent of the batch."""
    a, b = _random_graph(envs, n)
    x, x0 = RNG.normal(size=(envs, n, d)), RNG.normal(size=(envs, d))
    fast = DisagreementOperator(a, b)(x, x0)
    scale = (a.sum(-1) + b)[..., None] * np.abs(x) + b[..., None] * np.abs(x0[:, None]) + a @ np.abs(x)
    assert_equal_to_rounding(fast, reference_disagreement(a, b, x, x0), scale, ulps=2 * (n + 2))
    np.testing.assert_array_equal(disagreement(a, b, x, x0), fast)
    np.testing.assert_array_equal(DisagreementOperator(a[-1:], b[-1:])(x[-1:], x0[-1:])[0], fast[-1])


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
    scale = (a.sum(-1) + b)[..., None] * np.abs(x) + b[..., None] * np.abs(x0[:, None]) + a @ np.abs(x)
    assert_equal_to_rounding(by_edges, reference_disagreement(a, b, x, x0), scale, ulps=12)


def test_cos_sin_from_one_tangent():
    x = np.concatenate([RNG.uniform(-1e6, 1e6, 20000), RNG.uniform(-4, 4, 20000),
                        np.pi * np.arange(-8, 9) / 4, [0.0, 1e-300, -0.0]])
    cos, sin = cos_sin(x)
    ref_cos, ref_sin = reference_cos_sin(x)
    np.testing.assert_allclose(cos, ref_cos, rtol=0, atol=3e-16)
    np.testing.assert_allclose(sin, ref_sin, rtol=0, atol=3e-16)
    with np.errstate(invalid="ignore"):
        assert np.isnan(cos_sin(np.array([np.inf, -np.inf, np.nan]))).all()


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=40),
                  elements=st.floats(-1e6, 1e6)))
def test_cos_sin_equals_the_plain_form(x):
    """Within 3e-16 of ``np.cos``/``np.sin`` for any shape; an element gives the same bits
    alone as inside the array (the SIMD and the scalar tail of ``tan`` agree)."""
    cos, sin = cos_sin(x)
    ref_cos, ref_sin = reference_cos_sin(x)
    np.testing.assert_allclose(cos, ref_cos, rtol=0, atol=3e-16)
    np.testing.assert_allclose(sin, ref_sin, rtol=0, atol=3e-16)
    last = np.array([x.flat[-1]])
    np.testing.assert_array_equal(np.stack(cos_sin(last))[:, 0], [cos.flat[-1], sin.flat[-1]])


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


@pytest.mark.parametrize("rows", BATCHES)
@pytest.mark.parametrize("columns", [1, 13])
def test_stack_last_equals_the_plain_form(rows, columns):
    arrays = [RNG.normal(size=rows) for _ in range(columns)]
    out = stack_last(arrays)
    np.testing.assert_array_equal(out, reference_stack_last(arrays))
    assert out.flags.c_contiguous and out.dtype == np.float64


@pytest.mark.parametrize("lead", [(1,), (3,), (257,), (2, 5)])
@pytest.mark.parametrize("k, m", [(1, 1), (3, 2), (6, 6)])
def test_small_matvec_equals_the_plain_form(lead, k, m):
    """Term by term in index order: equal to ``v @ maps[n]`` to rounding, each row
    independent of the batch (bit for bit)."""
    n = 4
    v, maps = RNG.normal(size=(*lead, n, k)), RNG.normal(size=(n, k, m))
    out = small_matvec(v, maps)
    scale = reference_small_matvec(np.abs(v), np.abs(maps))
    assert_equal_to_rounding(out, reference_small_matvec(v, maps), scale, ulps=2 * k)
    np.testing.assert_array_equal(small_matvec(v[:1], maps)[0], out[0])
    in_index_order = functools.reduce(np.add, [v[..., i, None] * maps[:, i] for i in range(k)])
    np.testing.assert_array_equal(out, in_index_order)


@pytest.mark.parametrize("shape", [(5,), (1, 5), (3, 5), (257, 5), (4, 3, 5)])
def test_dynamic_unicycle_derivative_equals_eq3(shape):
    """The gain-folded rate pair against eq. 3 with the reconstructed ``m_w``, ``beta_w`` written out
    (``np.cos``/``np.sin``):
    equal to the rounding of the terms (rates of ~200 m/s^2 from torques of 1000 N m), and a row
    gives the same bits alone as in the batch."""
    robot = DynamicUnicycle()
    state = RNG.normal(size=shape) * np.array([10, 10, 4, 3, 3])
    torque = RNG.uniform(-1000, 1000, shape[:-1] + (2,))
    fast = robot.derivative(state, torque)
    np.testing.assert_allclose(fast, robot.reference_derivative(state, torque), rtol=1e-13, atol=1e-12)
    if len(shape) > 1:
        np.testing.assert_array_equal(robot.derivative(state[:1], torque[:1]), fast[:1])


@pytest.mark.parametrize("envs", BATCHES)
def test_dynamic_unicycle_derivative_with_wheel_radius_equals_eq3(envs):
    robot = DynamicUnicycle()
    state, torque = RNG.normal(size=(envs, 5)), RNG.uniform(-50, 50, (envs, 2))
    radius = RNG.uniform(0.12, 0.18, envs)
    fast = robot.derivative(state, torque, radius)
    np.testing.assert_allclose(fast, robot.reference_derivative(state, torque, radius),
                               rtol=1e-13, atol=1e-12)
    np.testing.assert_array_equal(robot.derivative(state[-1:], torque[-1:], radius[-1:]), fast[-1:])


@pytest.mark.parametrize("shape", [(1, 3), (257, 3), (2, 6, 3)])
def test_unicycle_derivative_equals_the_kinematics(shape):
    state, inputs = RNG.normal(size=shape) * 5, RNG.normal(size=shape[:-1] + (2,))
    v, theta = inputs[..., 0], state[..., 2]
    plain = np.stack([v * np.cos(theta), v * np.sin(theta), inputs[..., 1]], -1)
    np.testing.assert_allclose(Unicycle().derivative(state, inputs), plain,
                               rtol=0, atol=3e-16 * np.abs(v).max())


@pytest.mark.parametrize("radius", [None, 0.15])
def test_wheel_drive_terms_held_over_a_period(radius):
    robot = DynamicUnicycle()
    state, torque = RNG.normal(size=(9, 5)), RNG.uniform(-50, 50, (9, 2))
    radius = None if radius is None else np.full(9, radius)
    np.testing.assert_array_equal(robot.derivative(state, None, radius, robot.drive(torque, radius)),
                                  robot.derivative(state, torque, radius))


# ---- the numba backend of the arm (mrenvs.robots.kernels): the same bits as the NumPy path ----
def _numba_or_skip():
    from mrenvs.robots.kernels import numba_available

    if not numba_available():
        pytest.skip("numba is not installed (pip install 'mrenvs[numba]'): the compiled arm "
                    "kernels are not tested")


def _random_arm(n: int, gravity: bool, friction: bool, agents: int | None, backend: str) -> PlanarArm:
    """A random n-link arm; with ``agents``, one set of parameters per agent ``(agents, n)``."""
    rng = np.random.default_rng(100 * n + 10 * gravity + friction)
    lead = () if agents is None else (agents,)
    return PlanarArm(inertia=rng.uniform(0.7, 2.0, lead + (n,)),
                     coupling=np.triu(rng.uniform(0.1, 0.4, lead + (n, n)), 1),
                     link_lengths=rng.uniform(0.5, 1.0, n),
                     gravity=rng.uniform(0.2, 1.0, lead + (n,)) if gravity else None,
                     friction=rng.uniform(0.1, 0.3, lead + (n,)) if friction else None,
                     backend=backend)


@pytest.mark.parametrize("n", [2, 3, 4, 6])
@pytest.mark.parametrize("gravity", [True, False])
@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("agents", [None, 3])
def test_numba_forward_dynamics_is_the_numpy_kernel_bit_for_bit(n, gravity, friction, agents):
    _numba_or_skip()
    plain, compiled = (_random_arm(n, gravity, friction, agents, b) for b in ("numpy", "numba"))
    assert (plain.backend, compiled.backend) == ("numpy", "numba")
    for lead in [(), (3,), (1, 3), (257, 3), (70, 3)]:  # 257 x 3 rows: blocks and a partial one
        if agents is not None and lead[-1:] != (3,):
            continue
        state = RNG.uniform(-np.pi, np.pi, lead + (2 * n,))
        state[..., n:] *= 2.0
        tau = RNG.uniform(-5, 5, lead + (n,))
        np.testing.assert_array_equal(compiled.derivative(state, tau), plain.derivative(state, tau))
        q, dq = state[..., :n], state[..., n:]
        # torques shared by the batch (broadcast) and a strided output view
        shared = tau[..., :1, :] if lead else tau
        out = np.full(lead + (2 * n,), np.nan)
        compiled.forward_dynamics(q, dq, shared, out=out[..., n:])
        np.testing.assert_array_equal(out[..., n:], plain.forward_dynamics(q, dq, shared))
        assert np.isnan(out[..., :n]).all()  # nothing written outside the view


@pytest.mark.parametrize("n", [2, 3])
def test_numba_rows_do_not_depend_on_the_batch(n):
    _numba_or_skip()
    arm = _random_arm(n, True, True, None, "numba")
    state, tau = RNG.uniform(-3, 3, (129, 2, 2 * n)), RNG.uniform(-5, 5, (129, 2, n))
    batch = arm.derivative(state, tau)
    for row in (0, 63, 64, 128):
        np.testing.assert_array_equal(arm.derivative(state[row:row + 1], tau[row:row + 1])[0], batch[row])


def test_numba_forward_dynamics_keeps_ieee_results():
    """A NaN state gives NaN and a singular inertia inf/NaN, as on the NumPy path (no exception)."""
    _numba_or_skip()
    for n in (2, 3):
        plain, compiled = (_random_arm(n, True, True, None, b) for b in ("numpy", "numba"))
        state, tau = RNG.uniform(-1, 1, (4, 2 * n)), RNG.uniform(-1, 1, (4, n))
        state[1, 0] = np.nan
        with np.errstate(all="ignore"):
            np.testing.assert_array_equal(compiled.derivative(state, tau), plain.derivative(state, tau))
        singular = PlanarArm(np.zeros(n), np.zeros((n, n)), np.ones(n), backend="numba")
        with np.errstate(all="ignore"):
            result = singular.forward_dynamics(state[:, :n], state[:, n:], tau)
        assert not np.isfinite(result).any()
