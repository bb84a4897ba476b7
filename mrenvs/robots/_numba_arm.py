"""numba kernels of the planar arm's forward dynamics (see :mod:`mrenvs.robots.kernels`).

Each kernel is the element-by-element form of a NumPy method of
:class:`mrenvs.robots.PlanarArm`, with the same operations in the same order (so the same
rounding, up to the C library's ``tan``): :func:`forward_dynamics_two_link` of
``_forward_dynamics_two_link`` (eq. 53 and the 2 x 2 inverse), :func:`forward_dynamics_chain`
of ``_forward_dynamics_planes`` (the Cholesky solve in absolute link angles). Inputs are
flattened to ``(B, n)`` rows; the parameters are given per row, ``(B, n)`` and ``(B, n, n)``.

Importing this module imports numba; the kernels compile on their first call (or load
from numba's on-disk cache).
"""

from __future__ import annotations

import numba
import numpy as np

from ..core._numba_float import cos_sin_half

#: rows per block of :func:`forward_dynamics_chain` (its scratch arrays: a few KiB)
BLOCK = 64




@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def forward_dynamics_two_link(half_tan: np.ndarray, dq: np.ndarray, tau: np.ndarray, a: np.ndarray,
                              b: np.ndarray, c: np.ndarray, fd: np.ndarray, g: float,
                              gravity: bool, friction: bool, out: np.ndarray) -> None:
    """``q''`` of two links (eq. 53) into ``out`` ``(B, 2)``."""
    for i in range(dq.shape[0]):
        dq1, dq2 = dq[i, 0], dq[i, 1]
        a1, a2, b12 = a[i, 0], a[i, 1], b[i, 0, 1]
        cos2, sin2 = cos_sin_half(half_tan[i, 1])
        bc = b12 * cos2
        m12 = a2 + bc
        m11 = a1 + m12 + bc
        h = b12 * sin2
        r1 = tau[i, 0] + h * dq2 * (2 * dq1 + dq2)
        r2 = tau[i, 1] - h * dq1 ** 2
        if friction:
            r1 = r1 - fd[i, 0] * dq1
            r2 = r2 - fd[i, 1] * dq2
        if gravity:
            cos1, sin1 = cos_sin_half(half_tan[i, 0])
            g2 = g * c[i, 1] * (cos1 * cos2 - sin1 * sin2)
            r1 = r1 - (g * c[i, 0] * cos1 + g2)
            r2 = r2 - g2
        det = m11 * a2 - m12 * m12
        out[i, 0] = (a2 * r1 - m12 * r2) / det
        out[i, 1] = (m11 * r2 - m12 * r1) / det


@numba.njit(cache=True, error_model="numpy")  # IEEE results (inf, NaN) like NumPy
def forward_dynamics_chain(half_tan: np.ndarray, dq: np.ndarray, tau: np.ndarray, a: np.ndarray,
                           b: np.ndarray, c: np.ndarray, fd: np.ndarray, g: float,
                           gravity: bool, friction: bool, out: np.ndarray) -> None:
    """``q''`` of ``n`` links into ``out`` ``(B, n)``: ``M_phi phi'' = S^-T (tau - F_d q') - c
    - G_phi`` by Cholesky, then ``q''`` as differences of ``phi''``.

    In blocks of :data:`BLOCK` rows, each step of the solve over the whole block (the
    innermost loop runs over rows: the divisions and square roots vectorise, where one row
    at a time waits on each in turn)."""
    n = dq.shape[1]
    rows = dq.shape[0]
    dph2 = np.empty((n, BLOCK))
    cos_rel = np.empty((n, n, BLOCK))
    sin_rel = np.empty((n, n, BLOCK))
    cos_abs = np.empty((n, BLOCK))
    x = np.empty((n, n, BLOCK))
    cor = np.empty((n, BLOCK))
    force = np.empty((n, BLOCK))
    rhs = np.empty((n, BLOCK))
    low = np.empty((n, n, BLOCK))
    y = np.empty((n, BLOCK))
    ddphi = np.empty((n, BLOCK))
    dph = np.empty(BLOCK)
    acc = np.empty(BLOCK)
    for start in range(0, rows, BLOCK):
        m = min(BLOCK, rows - start)
        for r in range(m):
            dph[r] = dq[start + r, 0]
        for k in range(n):
            if k:
                for r in range(m):
                    dph[r] = dph[r] + dq[start + r, k]
            for r in range(m):
                dph2[k, r] = dph[r] * dph[r]
        if gravity:
            for k in range(n):
                for r in range(m):
                    cos_abs[k, r], y[k, r] = cos_sin_half(half_tan[start + r, k])  # y: sin until the solve
            for k in range(n):
                for l in range(k + 1, n):
                    for r in range(m):
                        ck, sk, cl, sl = cos_abs[k, r], y[k, r], cos_abs[l, r], y[l, r]
                        cos_rel[k, l, r] = cl * ck + sl * sk
                        sin_rel[k, l, r] = sl * ck - cl * sk
        else:
            for k in range(n - 1):
                for r in range(m):
                    cos_rel[k, k + 1, r], sin_rel[k, k + 1, r] = cos_sin_half(half_tan[start + r, k + 1])
            for k in range(n - 1):
                for l in range(k + 2, n):
                    for r in range(m):
                        cs, sn = cos_rel[k, l - 1, r], sin_rel[k, l - 1, r]
                        cj, sj = cos_rel[l - 1, l, r], sin_rel[l - 1, l, r]
                        cos_rel[k, l, r] = cs * cj - sn * sj
                        sin_rel[k, l, r] = sn * cj + cs * sj
        for k in range(n):
            for r in range(m):
                cor[k, r] = 0.0
        for k in range(n):
            for r in range(m):
                x[k, k, r] = a[start + r, k]
            for l in range(k + 1, n):
                for r in range(m):
                    bkl = b[start + r, k, l]
                    x[l, k, r] = bkl * cos_rel[k, l, r]
                    bs = bkl * sin_rel[k, l, r]
                    cor[k, r] = cor[k, r] - bs * dph2[l, r]  # b_kl sin(phi_k - phi_l) phi_l'^2
                    cor[l, r] = cor[l, r] + bs * dph2[k, r]
        for j in range(n):
            if friction:
                for r in range(m):
                    force[j, r] = tau[start + r, j] - fd[start + r, j] * dq[start + r, j]
            else:
                for r in range(m):
                    force[j, r] = tau[start + r, j]
        for k in range(n):
            if k + 1 < n:
                for r in range(m):
                    rhs[k, r] = (force[k, r] - force[k + 1, r]) - cor[k, r]
            else:
                for r in range(m):
                    rhs[k, r] = force[k, r] - cor[k, r]
            if gravity:
                for r in range(m):
                    rhs[k, r] = rhs[k, r] - g * c[start + r, k] * cos_abs[k, r]
        # Cholesky M_phi = L L^T (lower triangle), then two substitutions; every sum in the
        # order of the NumPy form, one term at a time over the block
        for i in range(n):
            for j in range(i + 1):
                for r in range(m):
                    acc[r] = x[i, j, r]
                for k in range(j):
                    for r in range(m):
                        acc[r] = acc[r] - low[i, k, r] * low[j, k, r]
                if i == j:
                    for r in range(m):
                        low[i, j, r] = np.sqrt(acc[r])
                else:
                    for r in range(m):
                        low[i, j, r] = acc[r] / low[j, j, r]
        for i in range(n):
            for r in range(m):
                acc[r] = rhs[i, r]
            for k in range(i):
                for r in range(m):
                    acc[r] = acc[r] - low[i, k, r] * y[k, r]
            for r in range(m):
                y[i, r] = acc[r] / low[i, i, r]
        for i in range(n - 1, -1, -1):
            for r in range(m):
                acc[r] = y[i, r]
            for k in range(i + 1, n):
                for r in range(m):
                    acc[r] = acc[r] - low[k, i, r] * ddphi[k, r]
            for r in range(m):
                ddphi[i, r] = acc[r] / low[i, i, r]
        for r in range(m):
            out[start + r, 0] = ddphi[0, r]
        for k in range(1, n):
            for r in range(m):
                out[start + r, k] = ddphi[k, r] - ddphi[k - 1, r]


@numba.njit(cache=True, inline="always", error_model="numpy")
def two_link_accelerations(a1: float, a2: float, b12: float, c1: float, c2: float, fd1: float, fd2: float,
                           g: float, gravity: bool, friction: bool, dq1: float, dq2: float, tau1: float,
                           tau2: float, half_tan1: float, half_tan2: float) -> tuple[float, float]:
    """``(q1'', q2'')`` of one two-link arm (eq. 53), the operations of
    :func:`forward_dynamics_two_link` for one row (for kernels that fuse more around it)."""
    cos2, sin2 = cos_sin_half(half_tan2)
    bc = b12 * cos2
    m12 = a2 + bc
    m11 = a1 + m12 + bc
    h = b12 * sin2
    r1 = tau1 + h * dq2 * (2 * dq1 + dq2)
    r2 = tau2 - h * (dq1 * dq1)
    if friction:
        r1 = r1 - fd1 * dq1
        r2 = r2 - fd2 * dq2
    if gravity:
        cos1, sin1 = cos_sin_half(half_tan1)
        g2 = g * c2 * (cos1 * cos2 - sin1 * sin2)
        r1 = r1 - (g * c1 * cos1 + g2)
        r2 = r2 - g2
    det = m11 * a2 - m12 * m12
    return (a2 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


@numba.njit(cache=True, inline="always", error_model="numpy")
def rk4_combine(stage: int, coef: float, h6: float, x: np.ndarray, k: np.ndarray, ks: np.ndarray,
                out: np.ndarray, r: int) -> None:
    """Row ``r`` of one RK4 stage of :func:`mrenvs.core.integrator.rk4_step`, with the same
    operations in the same order: ``k`` the slope of stage ``stage`` (0..3), ``ks (3, B, W)``
    the slopes kept for the last stage; ``out`` the next stage's state ``x + coef k``
    (stages 0-2, ``coef`` = h/2, h/2, h) or the step's result
    ``((((2 k2 + k1) + 2 k3) + k4) (h/6)) + x`` (stage 3, ``h6 = h/6``)."""
    w = x.shape[1]
    if stage < 3:
        for j in range(w):
            ks[stage, r, j] = k[j]
            out[r, j] = x[r, j] + coef * k[j]
    else:
        for j in range(w):
            acc = 2.0 * ks[1, r, j]
            acc = acc + ks[0, r, j]
            acc = acc + 2.0 * ks[2, r, j]
            acc = acc + k[j]
            out[r, j] = acc * h6 + x[r, j]


@numba.njit(cache=True, error_model="numpy")
def rk4_stage_arm(stage: int, coef: float, h6: float, x: np.ndarray, xs: np.ndarray, half_tan: np.ndarray,
                  tau: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, fd: np.ndarray, g: float,
                  gravity: bool, friction: bool, ks: np.ndarray, out: np.ndarray, dq: np.ndarray,
                  acc: np.ndarray) -> None:
    """One RK4 stage of the arm rows ``x (B, 2n)`` (``[q, q']``) under the held torque
    ``tau (B, n)``: the slope ``(q', q'')`` at the stage state ``xs`` (``half_tan``: the
    tangents of its half angles, by NumPy) by :func:`forward_dynamics_two_link` or
    :func:`forward_dynamics_chain`, then :func:`rk4_combine` into ``out``. ``dq``, ``acc``:
    ``(B, n)`` scratch for the stage's velocities and accelerations."""
    rows, n = tau.shape
    for r in range(rows):
        for j in range(n):
            dq[r, j] = xs[r, n + j]
    if n == 2:
        forward_dynamics_two_link(half_tan, dq, tau, a, b, c, fd, g, gravity, friction, acc)
    else:
        forward_dynamics_chain(half_tan, dq, tau, a, b, c, fd, g, gravity, friction, acc)
    k = np.empty(2 * n)
    for r in range(rows):
        for j in range(n):
            k[j] = xs[r, n + j]
            k[n + j] = acc[r, j]
        rk4_combine(stage, coef, h6, x, k, ks, out, r)



#: rows per block of :func:`rk4_stage_three_link`
THREE_LINK_BLOCK = 32


@numba.njit(cache=True, inline="always", error_model="numpy")
def three_link_accelerations(half_tan1: float, half_tan2: float, dq0: float, dq1: float, dq2: float,
                             a0: float, a1: float, a2: float, b01: float, b02: float, b12: float,
                             f0: float, f1: float, f2: float) -> tuple[float, float, float]:
    """``q''`` of one three-link arm without gravity under the joint forces ``f = tau - F_d q'``:
    :func:`forward_dynamics_chain`'s operations for ``n = 3`` in their order, each quantity
    a scalar (``half_tan1, half_tan2``: ``tan(q_2 / 2), tan(q_3 / 2)``)."""
    c01, s01 = cos_sin_half(half_tan1)
    c12, s12 = cos_sin_half(half_tan2)
    c02 = c01 * c12 - s01 * s12
    s02 = s01 * c12 + c01 * s12
    dph = dq0
    w0 = dph * dph
    dph = dph + dq1
    w1 = dph * dph
    dph = dph + dq2
    w2 = dph * dph
    # Coriolis terms b_kl sin(phi_k - phi_l) phi_l'^2, in the chain's order (k, l) = (0, 1), (0, 2), (1, 2)
    x10 = b01 * c01
    bs = b01 * s01
    cor0 = 0.0 - bs * w1
    cor1 = 0.0 + bs * w0
    x20 = b02 * c02
    bs = b02 * s02
    cor0 = cor0 - bs * w2
    cor2 = 0.0 + bs * w0
    x21 = b12 * c12
    bs = b12 * s12
    cor1 = cor1 - bs * w2
    cor2 = cor2 + bs * w1
    rhs0 = (f0 - f1) - cor0
    rhs1 = (f1 - f2) - cor1
    rhs2 = f2 - cor2
    # Cholesky M_phi = L L^T and the two substitutions
    l00 = np.sqrt(a0)
    l10 = x10 / l00
    l11 = np.sqrt(a1 - l10 * l10)
    l20 = x20 / l00
    l21 = (x21 - l20 * l10) / l11
    l22 = np.sqrt((a2 - l20 * l20) - l21 * l21)
    y0 = rhs0 / l00
    y1 = (rhs1 - l10 * y0) / l11
    y2 = ((rhs2 - l20 * y0) - l21 * y1) / l22
    p2 = y2 / l22
    p1 = (y1 - l21 * p2) / l11
    p0 = ((y0 - l10 * p1) - l20 * p2) / l00
    return p0, p1 - p0, p2 - p1


@numba.njit(cache=True, error_model="numpy")
def rk4_stage_three_link(stage: int, coef: float, h6: float, x: np.ndarray, xs: np.ndarray,
                         half_tan: np.ndarray, tau: np.ndarray, params: np.ndarray, friction: bool,
                         ks: np.ndarray, out: np.ndarray, half_next: np.ndarray) -> None:
    """:func:`rk4_stage_arm` of three links without gravity: the slope at the stage state
    ``xs (B, 6)`` (``half_tan (B, 2)``: ``tan`` of its half angles ``q_2 / 2, q_3 / 2``, by
    NumPy) by :func:`three_link_accelerations`, then :func:`rk4_combine`'s operations into
    ``out``; ``ks (3, 6, B)`` keeps the slopes for the last stage. Also writes ``half_next``,
    the half angles of ``out`` whose ``tan`` the next stage takes. ``params (P, 9)``:
    ``a_1..3, b_12, b_13, b_23, fd_1..3``, row ``r`` of the batch reading row ``r mod P``.

    In blocks of :data:`THREE_LINK_BLOCK` rows gathered into one local array, so that the
    arithmetic runs over a block in one loop that the compiler vectorises (the square roots
    and divisions of a row depend on each other: one row at a time waits on each in turn)."""
    rows, period = tau.shape[0], params.shape[0]
    blk = THREE_LINK_BLOCK
    # per row: x (6), half_tan (2), q' (3), forces (3), a (3), b_01, b_02, b_12, kept slopes (3 x 6)
    v = np.empty((38, blk))
    o = np.empty((12, blk))  # per row: out (6), the stage's slope (6)
    last = stage == 3
    pr = 0  # the parameter row of row g, g mod P (counted: an integer division costs more than a row)
    for start in range(0, rows, blk):
        m = min(blk, rows - start)
        for r in range(m):
            g = start + r
            for j in range(6):
                v[j, r] = x[g, j]
            v[6, r], v[7, r] = half_tan[g, 0], half_tan[g, 1]
            for j in range(3):
                dq = xs[g, 3 + j]
                v[8 + j, r] = dq
                v[11 + j, r] = tau[g, j] - params[pr, 6 + j] * dq if friction else tau[g, j]
                v[14 + j, r] = params[pr, j]
                v[17 + j, r] = params[pr, 3 + j]
            pr = pr + 1 if pr + 1 < period else 0
            if last:
                for s in range(3):
                    for j in range(6):
                        v[20 + 6 * s + j, r] = ks[s, j, g]
        for r in range(m):
            o[9, r], o[10, r], o[11, r] = three_link_accelerations(
                v[6, r], v[7, r], v[8, r], v[9, r], v[10, r], v[14, r], v[15, r], v[16, r], v[17, r],
                v[18, r], v[19, r], v[11, r], v[12, r], v[13, r])
            o[6, r], o[7, r], o[8, r] = v[8, r], v[9, r], v[10, r]
        if last:  # ((((2 k2 + k1) + 2 k3) + k4) (h/6)) + x
            for j in range(6):
                for r in range(m):
                    acc = 2.0 * v[26 + j, r]
                    acc = acc + v[20 + j, r]
                    acc = acc + 2.0 * v[32 + j, r]
                    acc = acc + o[6 + j, r]
                    o[j, r] = acc * h6 + v[j, r]
        else:  # x + coef k
            for j in range(6):
                for r in range(m):
                    o[j, r] = v[j, r] + coef * o[6 + j, r]
        for r in range(m):
            g = start + r
            for j in range(6):
                out[g, j] = o[j, r]
            if not last:
                for j in range(6):
                    ks[stage, j, g] = o[6 + j, r]
            half_next[g, 0] = 0.5 * o[1, r]
            half_next[g, 1] = 0.5 * o[2, r]
