"""The compiled control period of manipulator consensus (numba; ``MRENVS_KERNELS=numba``).

:meth:`ManipulatorConsensus.derivative <mrenvs.tasks.manipulator_consensus.ManipulatorConsensus.derivative>`
is the readable reference: the follower plant (eq. 1 with the disturbance of eq. 55), the
leader differentiator (eq. 12) and the cascaded observer (eq. 11) over the graph held in each
env, evaluated by :func:`mrenvs.core.integrator.rk4_step` at four stages per RK4 step, some
sixty NumPy calls each. :func:`integrate_period` does the same RK4 steps with one compiled
call per stage (:func:`period_stage`) over the batch packed into one ``(E, W)`` array:

* the time functions (leader, disturbance) come from NumPy's
  :func:`~mrenvs.core.trig.cos_sin` at the stage times, and the tangents of the half joint
  angles from NumPy's ``tan`` before each stage (the only transcendental functions of the
  step, so no C library's rounding differs from the reference's);
* every slope is the reference's operations in its order: the two-link accelerations of
  :func:`mrenvs.robots._numba_arm.two_link_accelerations`; the disagreement of eq. 11 as
  ``(d_i + b_i) y_i - b_i y0`` minus ``a_ij y_j`` for the in-neighbours ``j`` in ascending
  order (:class:`~mrenvs.network.graphs.DisagreementOperator`, whose products are exact);
* the stage combinations are :func:`~mrenvs.robots._numba_arm.rk4_combine`.

So a trajectory has the reference's bits (tests/test_kernels_arm_period.py), up to the
sign of a zero. Where a state is not finite, the reference's disagreements (one BLAS
product of an env's whole row) are NaN for every follower of that env, and so are the
kernels' (:func:`_finite`); a BLAS that skipped zero factors would not spread the NaN.

Importing this module imports numba.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from ..core._numba_float import maximum, minimum
from ..core.integrator import State
from ..core.trig import cos_sin
from ..robots._numba_arm import rk4_combine, two_link_accelerations

#: the state keys in the packed order, with the estimation layer and without (``observer="exact"``)
KEYS = ("q", "dq", "x_hat", "v_hat", "a_hat", "z_x", "z_v", "z_a")
EXACT_KEYS = ("q", "dq")


@numba.njit(cache=True, inline="always", error_model="numpy")
def _sign(v: float) -> float:
    """``np.sign`` of a float (NaN stays NaN); selects, not branches (the sign of a state
    error is no better than a coin toss for a branch predictor)."""
    s = (1.0 if v > 0.0 else 0.0) - (1.0 if v < 0.0 else 0.0)
    return v if v != v else s


@numba.njit(cache=True, inline="always", error_model="numpy")
def _finite(row: np.ndarray, lo: int, hi: int) -> bool:
    """Whether ``row[lo:hi]`` is all finite. The reference forms every disagreement of an env
    as one BLAS product of its whole row with factors that are zero off a few entries, so a
    single non-finite entry makes all of that env's disagreements NaN (``0 * inf`` and
    ``0 * NaN`` are NaN); the kernels reproduce that."""
    for j in range(lo, hi):
        if not np.isfinite(row[j]):
            return False
    return True






@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def period_stage(stage: int, coef: float, h6: float, x: np.ndarray, xs: np.ndarray, half_tan: np.ndarray,
                 cos_t: np.ndarray, sin_t: np.ndarray, torque: np.ndarray, disturbed: bool, exact: bool,
                 graph: np.ndarray, adjacency: np.ndarray, neighbours: np.ndarray, counts: np.ndarray,
                 pinning: np.ndarray, diagonal: np.ndarray, r_bar: np.ndarray, gains: np.ndarray,
                 partial: float, a: np.ndarray, b: np.ndarray, c: np.ndarray, fd: np.ndarray, g: float,
                 gravity: bool, friction: bool, ks: np.ndarray, out: np.ndarray) -> None:
    """One RK4 stage: the slope of every env at the stage state ``xs (E, W)`` and its
    combination into ``out`` (:func:`rk4_combine`). ``half_tan (E, 2N)``: ``tan(q/2)`` of
    ``xs``; ``cos_t, sin_t (E,)``: of ``t/2`` at the stage time; ``torque (E, N, 2)``: the
    held ``Q(u)``; ``graph (E,)`` indexes ``adjacency (K, N, N)``, ``pinning (K, N)``,
    ``diagonal = d + b (K, N)`` and each follower's in-neighbours, ascending, ``neighbours
    (K, N, N)`` (the first ``counts (K, N)`` of each row); ``r_bar (E,)``: the held ratio, and
    ``gains``: ``delta1..4`` of eq. 12 and ``kx, rx, kv, rv, ka, ra`` of eq. 11 (the gains
    ``k + r_k r_bar`` of :class:`~mrenvs.tasks.manipulator_consensus.EstimationGains`);
    ``a, b, c, fd``: the plant's parameter rows ``(E N, ...)``, or one row shared by every arm."""
    envs, n = torque.shape[0], torque.shape[1]
    w = x.shape[1]
    shared = 1 if a.shape[0] == 1 else 0  # one set of plant parameters for every arm
    k = np.empty(w)
    dq0 = 2 * n
    xh, vh, ah = 4 * n, 6 * n, 8 * n
    zx, zv, za = 10 * n, 10 * n + 2, 10 * n + 4
    x0 = np.empty(2)
    v0 = np.empty(2)
    for e in range(envs):
        ct, st = cos_t[e], sin_t[e]
        # plant, eq. 1 with tau_d of eq. 55
        for i in range(n):
            r = e * n + i if shared == 0 else 0
            dq1, dq2 = xs[e, dq0 + 2 * i], xs[e, dq0 + 2 * i + 1]
            tau1, tau2 = torque[e, i, 0], torque[e, i, 1]
            if disturbed:
                tau1 = tau1 + (1.0 + 0.5 * st)
                tau2 = tau2 + (0.5 + 0.5 * ct)
            dd1, dd2 = two_link_accelerations(a[r, 0], a[r, 1], b[r, 0, 1], c[r, 0], c[r, 1], fd[r, 0],
                                              fd[r, 1], g, gravity, friction, dq1, dq2, tau1, tau2,
                                              half_tan[e, 2 * i], half_tan[e, 2 * i + 1])
            k[2 * i] = dq1
            k[2 * i + 1] = dq2
            k[dq0 + 2 * i] = dd1
            k[dq0 + 2 * i + 1] = dd2
        if not exact:
            x0[0], x0[1] = st, 2.0 * ct  # eq. 54
            v0[0], v0[1] = 0.5 * ct, -st
            r = r_bar[e]  # the operations of EstimationGains.at
            gzx, gzv = gains[0] + gains[1] * r, gains[2] + gains[3] * r
            gxh, gvh, gah = gains[4] + gains[5] * r, gains[6] + gains[7] * r, gains[8] + gains[9] * r
            for d in range(2):  # eq. 12
                e1 = xs[e, zx + d] - x0[d]
                k[zx + d] = xs[e, zv + d] - gzx * e1
                k[zv + d] = xs[e, za + d] - gzv * e1
                k[za + d] = -partial * _sign(e1)
            kg = graph[e]
            row = xs[e]
            # where an estimate (or z_a, the acceleration's leader input) is not finite, all of
            # the env's disagreements of that signal are NaN, as in the reference (_finite)
            fx, fv = _finite(row, xh, vh), _finite(row, vh, ah)
            fa = _finite(row, ah, zx) and _finite(row, za, za + 2)
            for i in range(n):  # eq. 11
                dg, bi = diagonal[kg, i], pinning[kg, i]
                for d in range(2):
                    ex = dg * xs[e, xh + 2 * i + d] - bi * x0[d]
                    ev = dg * xs[e, vh + 2 * i + d] - bi * v0[d]
                    ea = dg * xs[e, ah + 2 * i + d] - bi * xs[e, za + d]
                    for m in range(counts[kg, i]):  # the j with a_ij > 0, ascending
                        j = neighbours[kg, i, m]
                        aij = adjacency[kg, i, j]
                        ex = ex - aij * xs[e, xh + 2 * j + d]
                        ev = ev - aij * xs[e, vh + 2 * j + d]
                        ea = ea - aij * xs[e, ah + 2 * j + d]
                    if not fx:
                        ex = np.nan
                    if not fv:
                        ev = np.nan
                    if not fa:
                        ea = np.nan
                    k[xh + 2 * i + d] = xs[e, vh + 2 * i + d] - gxh * ex
                    k[vh + 2 * i + d] = xs[e, ah + 2 * i + d] - gvh * ev
                    k[ah + 2 * i + d] = -gah * ea
        rk4_combine(stage, coef, h6, x, k, ks, out, e)


def integrate_period(task: Any, x: State, substeps: int) -> State:
    """The state after one control period of ``task`` (a
    :class:`~mrenvs.tasks.manipulator_consensus.ManipulatorConsensus` whose period input is
    held in ``task.held``) from ``x`` at ``task.t``: ``substeps`` RK4 steps, each stage by
    :func:`period_stage`. Returns a new state dict (views of one packed array)."""
    keys = EXACT_KEYS if task.exact else KEYS
    envs, n = task.num_envs, task.n_agents
    constants = task.__dict__.get("_compiled_period")
    if constants is None:
        constants = _constants(task, keys)
        task._compiled_period = constants
    adjacency, pinning, diagonal, gains, partial, fields, flags, neighbours, counts = constants
    plant = task.plant
    # one row when every arm shares the parameters (the usual case), else one per arm
    rows = plant.parameter_rows(() if plant.a.ndim == 1 and plant.c.ndim == 1 and plant.fd.ndim == 1
                                and plant.b.ndim == 2 else (envs, n))
    if rows[0].shape[0] not in (1, envs * n):
        rows = plant.parameter_rows((envs, n))
    # scratch kept between periods (fresh buffers of this size cost page faults every
    # period): the packed start, two stage states, the slopes; the result is a new array
    width = fields[-1][2]
    scratch = task.__dict__.get("_compiled_scratch")
    if scratch is None or scratch[0].shape != (envs, width):
        scratch = (np.empty((envs, width)), np.empty((envs, width)), np.empty((envs, width)),
                   np.empty((3, envs, width)))
        task._compiled_scratch = scratch
    start, stage_a, stage_b, slopes = scratch
    last = task.__dict__.get("_compiled_result")
    if last is not None and all(x[key] is view for key, view in zip(keys, last[1])):
        packed = last[0]  # x is the last period's result (views of one array): read it, never write it
    else:
        packed = np.concatenate([x[key].reshape(envs, -1) for key in keys], axis=1, out=start)
    held = task.held
    h = task.dt / substeps
    coefs = (0.5 * h, 0.5 * h, h, 0.0)
    times = (0, 1, 1, 2)  # the stage's instant: t_j, t_j + h/2 (twice), t_j + h
    torque, graph, r_bar = held.torque, held.graph, held.r
    for j in range(substeps):
        tj = task.t + j * h
        cos_t, sin_t = cos_sin(0.5 * np.stack([tj, tj + 0.5 * h, tj + h]))
        xs = packed
        for stage in range(4):
            half = 0.5 * xs[:, :2 * n]
            np.tan(half, out=half)
            # stages 0-2 alternate between the scratch states; the last writes the step's result
            # (a new array for the period's, else the packed start, in place where the step
            # started there: each entry of x is read just before it is written)
            if stage < 3:
                out = stage_a if stage % 2 == 0 else stage_b
            else:
                out = np.empty_like(packed) if j == substeps - 1 else start
            period_stage(stage, coefs[stage], h / 6.0, packed, xs, half, cos_t[times[stage]],
                         sin_t[times[stage]], torque, flags[0], flags[1], graph, adjacency, neighbours,
                         counts, pinning, diagonal,
                         r_bar, gains, partial, *rows, *flags[2:], slopes, out)
            xs = out
        packed = xs
    result = {key: packed[:, lo:hi].reshape(shape) for key, lo, hi, shape in fields}
    views = tuple(result[key] for key in keys)
    # borrowed next period only while every entry is a view of it (in-place writes, a reset's, reach it)
    task._compiled_result = (packed, views) if all(v.base is packed for v in views) else None
    return result


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def sample_kernel(q: np.ndarray, dq: np.ndarray, x0: np.ndarray, v0: np.ndarray, a0: np.ndarray,
                  a_hat: np.ndarray, graph: np.ndarray, adjacency: np.ndarray, neighbours: np.ndarray,
                  counts: np.ndarray, pinning: np.ndarray, diagonal: np.ndarray, eta_l: np.ndarray,
                  eta_u: np.ndarray, blow_up_velocity: float,
                  e: np.ndarray, ev: np.ndarray, ex: np.ndarray, margin: np.ndarray, outside: np.ndarray,
                  e_sq: np.ndarray, ev_sq: np.ndarray, ex_sq: np.ndarray, abs_e: np.ndarray,
                  violations: np.ndarray, min_margin: np.ndarray, acc_sq: np.ndarray, blow_up: np.ndarray,
                  outside_any: np.ndarray, ex_sq_sum: np.ndarray, ev_sq_sum: np.ndarray,
                  x_hat: np.ndarray, follower: np.ndarray) -> None:
    """The errors of a sample instant (``ManipulatorConsensus._measure``) and their reductions
    (``ManipulatorConsensus._reductions`` and the reward's sums), every value by the NumPy
    form's operations: ``e = q - x0``, ``e_v = q' - v0``, ``e_x`` of eq. 13 (the
    disagreement as in :func:`period_stage`), ``margin = 1 - |e_x| / eta`` (``eta_u`` where
    ``e_x > 0``), sums in index order (:func:`mrenvs.core.linalg.reduce_short_axis`) and
    minima that keep a NaN. ``follower (5, E, N)``: the per-step metrics of the sample
    (``ManipulatorConsensus.metrics``): the largest ``|e|``, ``|e_v|``, ``|e_x|`` and
    ``|x_hat - x0|`` over the joints and the smallest margin."""
    envs, n = q.shape[0], q.shape[1]
    size = float(2 * n)
    for env in range(envs):
        kg = graph[env]
        spread = not _finite(q[env].ravel(), 0, 2 * n)  # every e_x NaN, as in the reference (_finite)
        finite, fast, violated = True, False, False
        low, acc = 0.0, 0.0
        for i in range(n):
            dg, bi = diagonal[kg, i], pinning[kg, i]
            out_i = False
            for d in range(2):
                qq, vv = q[env, i, d], dq[env, i, d]
                ee = qq - x0[env, d]
                evv = vv - v0[env, d]
                exx = dg * qq - bi * x0[env, d]
                for m in range(counts[kg, i]):  # the j with a_ij > 0, ascending
                    j = neighbours[kg, i, m]
                    exx = exx - adjacency[kg, i, j] * q[env, j, d]
                if spread:
                    exx = np.nan
                eta = eta_u[env] if exx > 0 else eta_l[env]
                m = 1.0 - np.abs(exx) / eta
                off = not m > 0
                e[env, i, d], ev[env, i, d], ex[env, i, d] = ee, evv, exx
                margin[env, i, d], outside[env, i, d] = m, off
                e_sq[env, i, d], ev_sq[env, i, d], ex_sq[env, i, d] = ee * ee, evv * evv, exx * exx
                abs_e[env, i, d] = np.abs(ee)
                # bitwise, not short-circuit: selects instead of data-dependent branches
                finite = finite & np.isfinite(qq) & np.isfinite(vv)
                fast = fast | (np.abs(vv) > blow_up_velocity)
                violated = violated | off
                out_i = out_i | off
                da = a_hat[env, i, d] - a0[env, d]
                first = (i == 0) & (d == 0)
                acc = da * da if first else acc + da * da
                # np.minimum's reduction: the first value, then a NaN wins
                low = m if first | ((low == low) & ((m != m) | (m < low))) else low
            outside_any[env, i] = out_i
            follower[0, env, i] = maximum(abs_e[env, i, 0], abs_e[env, i, 1])
            follower[1, env, i] = maximum(np.abs(ev[env, i, 0]), np.abs(ev[env, i, 1]))
            follower[2, env, i] = maximum(np.abs(ex[env, i, 0]), np.abs(ex[env, i, 1]))
            follower[3, env, i] = minimum(margin[env, i, 0], margin[env, i, 1])
            follower[4, env, i] = maximum(np.abs(x_hat[env, i, 0] - x0[env, 0]),
                                       np.abs(x_hat[env, i, 1] - x0[env, 1]))
            ex_sq_sum[env, i] = ex_sq[env, i, 0] + ex_sq[env, i, 1]
            ev_sq_sum[env, i] = ev_sq[env, i, 0] + ev_sq[env, i, 1]
        violations[env], min_margin[env], acc_sq[env] = violated, low, acc / size
        blow_up[env] = not finite or fast


def measure(task: Any) -> tuple[Any, Any]:
    """``(Sample, SampleReductions)`` of ``task`` at ``task.t``
    (:meth:`~mrenvs.tasks.manipulator_consensus.ManipulatorConsensus._measure`'s values): the
    leader, the graph index and the funnel by NumPy, the rest by :func:`sample_kernel`."""
    from .manipulator_consensus_paper import funnel_bound, leader_state
    from .manipulator_consensus_reward import BLOW_UP_VELOCITY
    from .manipulator_consensus_sample import Sample, SampleReductions

    t, cfg, net = task.t, task.config, task.network
    q, dq = task.x["q"], task.x["dq"]
    x0, v0, a0 = leader_state(t)
    graph = net.index_at(t)
    eta_l, deta_l = funnel_bound(t, cfg.eta_l0, cfg.eta_linf, cfg.upsilon, cfg.t_f)
    eta_u, deta_u = ((eta_l, deta_l) if (cfg.eta_u0, cfg.eta_uinf) == (cfg.eta_l0, cfg.eta_linf)
                     else funnel_bound(t, cfg.eta_u0, cfg.eta_uinf, cfg.upsilon, cfg.t_f))
    x_hat, v_hat, a_hat = task.estimates(t)
    envs, n = task.num_envs, task.n_agents
    constants = task.__dict__.get("_compiled_period") or _constants(task, EXACT_KEYS if task.exact else KEYS)
    task._compiled_period = constants
    adjacency, pinning, diagonal = constants[:3]
    neighbours, counts = constants[7:9]
    channel = (envs, n, 2)
    e, ev, ex, margin = (np.empty(channel) for _ in range(4))
    outside = np.empty(channel, dtype=bool)
    r = SampleReductions(funnel_violations=np.empty(envs, dtype=bool), min_funnel_margin=np.empty(envs),
                         observer_acc_error_sq=np.empty(envs), blow_up=np.empty(envs, dtype=bool),
                         e_sq=np.empty(channel), ev_sq=np.empty(channel), ex_sq=np.empty(channel),
                         abs_e=np.empty(channel), outside_any=np.empty((envs, n), dtype=bool),
                         ex_sq_sum=np.empty((envs, n)), ev_sq_sum=np.empty((envs, n)))
    follower = np.empty((5, envs, n))
    r.metrics = {name: follower[k] for k, name in enumerate(
        ("tracking_error", "velocity_error", "consensus_error", "funnel_margin", "observer_error"))}
    # the states as they are (views of the packed period result): the kernels take strides
    sample_kernel(np.asarray(q, dtype=float), np.asarray(dq, dtype=float), x0, v0, a0,
                  np.asarray(a_hat, dtype=float), graph, adjacency, neighbours, counts, pinning,
                  diagonal, eta_l, eta_u,
                  float(BLOW_UP_VELOCITY), e, ev, ex, margin, outside, r.e_sq, r.ev_sq, r.ex_sq, r.abs_e,
                  r.funnel_violations, r.min_funnel_margin, r.observer_acc_error_sq, r.blow_up, r.outside_any,
                  r.ex_sq_sum, r.ev_sq_sum, np.asarray(x_hat, dtype=float), follower)
    s = Sample(t=t, graph=graph, A=net.A[graph], b=net.b[graph], x0=x0, v0=v0, a0=a0, e=e, ev=ev, ex=ex,
               margin=margin, outside=outside, eta_l=eta_l, eta_u=eta_u, deta_l=deta_l, deta_u=deta_u,
               x_hat=x_hat, v_hat=v_hat, a_hat=a_hat)
    return s, r

#: the observation's fields in the order :func:`observe_kernel` takes their first columns
OBS_FIELDS = ("q", "dq", "a_row", "b", "neighbours", "x0", "v0", "x_hat", "v_hat", "a_hat", "t", "r_bar",
              "eta_l", "eta_u", "deta_l", "deta_u", "torque")


@numba.njit(cache=True, error_model="numpy")
def observe_kernel(q: np.ndarray, dq: np.ndarray, adjacency: np.ndarray, pinning: np.ndarray,
                   graph: np.ndarray, held: np.ndarray, masks: np.ndarray, pinned: np.ndarray, x0: np.ndarray,
                   v0: np.ndarray, x_hat: np.ndarray, v_hat: np.ndarray, a_hat: np.ndarray, t: np.ndarray,
                   r_bar: np.ndarray, eta_l: np.ndarray, eta_u: np.ndarray, deta_l: np.ndarray,
                   deta_u: np.ndarray, torque: np.ndarray, cols: np.ndarray, obs: np.ndarray) -> None:
    """``ManipulatorConsensus.observe`` before its saturation, written into the float32
    ``obs (E, N, W)``: each field cast as NumPy's assignment casts (round to nearest), the
    neighbours' slots the float64 product of the held states and the graph's mask, and the
    leader's ``(x0, v0)`` cast first and then multiplied by the pinning mask (the reference's
    in-place product on the float32 field). ``held (E, 1 or N, N slot)``; ``cols``: the first
    column of each of :data:`OBS_FIELDS`."""
    envs, n = q.shape[0], q.shape[1]
    width = masks.shape[2]
    shared = held.shape[1] == 1  # one copy of the states for every receiver
    cq, cdq, ca, cb, cn, cx0, cv0, cxh, cvh, cah = cols[0], cols[1], cols[2], cols[3], cols[4], cols[5], \
        cols[6], cols[7], cols[8], cols[9]
    ct, cr, cel, ceu, cdl, cdu, ctau = cols[10], cols[11], cols[12], cols[13], cols[14], cols[15], cols[16]
    for e in range(envs):
        kg = graph[e]
        tt, rr = np.float32(t[e]), np.float32(r_bar[e])
        el, eu = np.float32(eta_l[e]), np.float32(eta_u[e])
        dl, du = np.float32(deta_l[e]), np.float32(deta_u[e])
        for i in range(n):
            row = 0 if shared else i
            p = pinned[kg, i]
            for d in range(2):
                obs[e, i, cq + d] = np.float32(q[e, i, d])
                obs[e, i, cdq + d] = np.float32(dq[e, i, d])
                obs[e, i, cx0 + d] = np.float32(np.float64(np.float32(x0[e, d])) * p)
                obs[e, i, cv0 + d] = np.float32(np.float64(np.float32(v0[e, d])) * p)
                obs[e, i, cxh + d] = np.float32(x_hat[e, i, d])
                obs[e, i, cvh + d] = np.float32(v_hat[e, i, d])
                obs[e, i, cah + d] = np.float32(a_hat[e, i, d])
                obs[e, i, ctau + d] = np.float32(torque[e, i, d])
            for j in range(n):
                obs[e, i, ca + j] = np.float32(adjacency[kg, i, j])
            obs[e, i, cb] = np.float32(pinning[kg, i])
            for c in range(width):
                obs[e, i, cn + c] = np.float32(held[e, row, c] * masks[kg, i, c])
            obs[e, i, ct], obs[e, i, cr] = tt, rr
            obs[e, i, cel], obs[e, i, ceu], obs[e, i, cdl], obs[e, i, cdu] = el, eu, dl, du


def observe(task: Any) -> np.ndarray:
    """``task``'s observation buffer filled by :func:`observe_kernel` (before the saturation
    of :meth:`~mrenvs.tasks.manipulator_consensus.ManipulatorConsensus.observe`)."""
    s = task.sample
    q, dq = task.x["q"], task.x["dq"]
    states = task._states
    states.q = q
    states.dq = dq
    held = task.messages.receive(states.array[:, None])  # (E, 1 or N, N, slot)
    envs = len(q)
    cols = task.__dict__.get("_compiled_obs_cols")
    if cols is None:
        cols = np.array([task.obs_layout.slice(name).start for name in OBS_FIELDS], dtype=np.int64)
        task._compiled_obs_cols = cols
        task._compiled_pinned = np.ascontiguousarray(task._pinned[..., 0])
    adjacency, pinning = task._compiled_period[:2] if "_compiled_period" in task.__dict__ else (
        np.ascontiguousarray(task.network.A, dtype=float), np.ascontiguousarray(task.network.b, dtype=float))

    def rows(v: np.ndarray) -> np.ndarray:  # float64, strides kept (no copy of a view)
        return np.asarray(v, dtype=float)

    observe_kernel(rows(q), rows(dq), adjacency, pinning, s.graph,
                   rows(held.reshape(envs, held.shape[1], -1)), task._neighbour_masks, task._compiled_pinned,
                   s.x0, s.v0, rows(s.x_hat), rows(s.v_hat), rows(s.a_hat), rows(s.t), task.env_ratio(s.t),
                   s.eta_l, s.eta_u, s.deta_l, s.deta_u, task.u, cols, task._obs)
    return task._obs

def _constants(task: Any, keys: tuple[str, ...]) -> tuple:
    """What :func:`integrate_period` passes unchanged every period: the graph tables, the
    estimation constants, the plant's flags and the packed layout."""
    from .manipulator_consensus_paper import DIFFERENTIATOR, OBSERVER_GAINS

    net, plant = task.network, task.plant
    dc, og = DIFFERENTIATOR, OBSERVER_GAINS
    gains = np.array([dc.delta1, dc.delta2, dc.delta3, dc.delta4, og.kx, og.rx, og.kv, og.rv, og.ka, og.ra])
    fields, start = [], 0
    for key in keys:
        shape = task.x[key].shape
        width = int(np.prod(shape[1:]))
        fields.append((key, start, start + width, shape))
        start += width
    flags = (bool(task.config.disturbance), bool(task.exact), float(plant.g), bool(plant._gravity),
             bool(plant._friction))
    # each graph's in-neighbours (a_ij > 0) in ascending order: the kernels' sums skip the
    # zero weights without a branch on each entry (envs on different graphs defeat its prediction)
    adjacency = np.ascontiguousarray(net.A, dtype=float)
    counts = (adjacency > 0).sum(-1).astype(np.int64)
    neighbours = np.argsort(~(adjacency > 0), axis=-1, kind="stable").astype(np.int64)
    return (adjacency, np.ascontiguousarray(net.b, dtype=float),
            np.ascontiguousarray(net.degree + net.b, dtype=float), gains, float(dc.partial), tuple(fields),
            flags, neighbours, counts)


__all__ = ["EXACT_KEYS", "KEYS", "OBS_FIELDS", "integrate_period", "measure", "observe", "observe_kernel",
           "period_stage", "sample_kernel"]
