"""Planar n-link arm (revolute joints, relative angles) in Euler-Lagrange form.

The model is written in the lumped inertial parameters of a planar chain, which
is what the papers give (eq. 53/Table 1 of the manipulator-consensus paper, the
(M1) mapping of Table I of the delayed-sync paper; docs/tasks/delayed_sync.md). With absolute link angles
``phi_k = q_1 + ... + q_k`` (``phi = S q``, ``S`` lower-triangular ones) the
kinetic energy is::

    T = 1/2 sum_k a_k phi_k'^2 + sum_{k<l} b_kl cos(phi_l - phi_k) phi_k' phi_l'

so ``M(q) = S^T M_phi S`` with ``M_phi[k, k] = a_k`` and
``M_phi[k, l] = b_kl cos(phi_l - phi_k)``. The potential is
``g sum_k c_k sin(phi_k)`` (``c_k``: lumped mass x length; zero for a horizontal
arm), giving ``G(q) = S^T [g c_k cos(phi_k)]``. ``C(q, q')`` is the Christoffel
form, so ``M' - 2C`` is skew-symmetric. Viscous friction ``F_d q'``.

Two-link arm of eq. 53: ``a_1 = J1 + m2 l1^2``, ``a_2 = J2 + m2 l2^2 / 4``,
``b_12 = m2 l1 l2 / 2``, ``c_1 = (m1/2 + m2)``, ``c_2 = m2 l2 / 2`` (see
:func:`two_link_arm`). Three-link arm of Table I: ``a = theta``,
``b_12 = rho_1``, ``b_13 = rho_2``, ``b_23 = rho_3``, no gravity.

State ``(q_1..q_n, q_1'..q_n')``, input joint torques ``(tau_1..tau_n)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..core.integrator import integrate
from ..core.trig import cos_sin
from .base import RobotModel
from .kernels import kernel_backend, numba_arm

#: Up to this many arms in a batch :meth:`PlanarArm.forward_dynamics` runs arm by arm on
#: Python floats (a single env's handful of arms): there every NumPy call over the batch
#: costs a microsecond or more of fixed overhead for a few elements.
SCALAR_ROWS = 16


def _two_link_accelerations(a1: Any, a2: Any, b12: Any, c1: Any, c2: Any, fd1: Any, fd2: Any, g: float,
                            gravity: bool, friction: bool, dq1: Any, dq2: Any, tau1: Any, tau2: Any,
                            cos1: Any, sin1: Any, cos2: Any, sin2: Any) -> tuple[Any, Any]:
    """``(q1'', q2'')`` of the two-link arm (eq. 53): ``M`` in closed form, ``C q'`` as
    ``[-h q2' (2 q1' + q2'), h q1'^2]`` with ``h = b12 sin q2``, ``G`` with ``cos(q1 + q2)``
    by addition, and the 2 x 2 inverse. Every argument a plane of the batch or a Python
    float (one arm): the same operations in the same order, so the same bits."""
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
        g2 = g * c2 * (cos1 * cos2 - sin1 * sin2)
        r1 = r1 - (g * c1 * cos1 + g2)
        r2 = r2 - g2
    det = m11 * a2 - m12 * m12
    return (a2 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def _link_trig(n: int, gravity: bool, pairs: list) -> tuple[list[dict], list | None]:
    """``(rel, absolute)`` from the ``(cos, sin)`` pairs of :meth:`PlanarArm._angle_trig`:
    ``rel[k][l]`` is ``(cos, sin)`` of ``phi_l - phi_k = q_(k+1) + ... + q_l`` for
    ``k < l``, ``absolute[k]`` that of ``phi_k`` with gravity (else None), by the
    addition theorems. Planes or Python floats alike."""
    rel: list[dict] = [{} for _ in range(n)]
    if gravity:
        for k in range(n):
            ck, sk = pairs[k]
            for l in range(k + 1, n):
                cl, sl = pairs[l]
                rel[k][l] = (cl * ck + sl * sk, sl * ck - cl * sk)
        return rel, pairs
    for k in range(n - 1):
        cos, sin = pairs[k + 1]
        rel[k][k + 1] = (cos, sin)
        for l in range(k + 2, n):
            cj, sj = pairs[l]
            cos, sin = cos * cj - sin * sj, sin * cj + cos * sj
            rel[k][l] = (cos, sin)
    return rel, None


def _chain_accelerations(n: int, a: list, b: list, c: list, fd: list, g: float, gravity: bool,
                         friction: bool, dq: list, tau: list, rel: list[dict], absolute: list | None,
                         sqrt: Callable[[Any], Any]) -> list:
    """The absolute accelerations ``phi''`` of an ``n``-link chain, each a plane of the
    batch or a Python float (one arm; ``sqrt`` is ``np.sqrt`` or ``math.sqrt``).

    With ``M = S^T M_phi S``, and the velocity products and gravity ``S^T (c + G_phi)``
    (:meth:`PlanarArm.coriolis_vector`), ``M q'' = tau - F_d q' - S^T (c + G_phi)`` reads
    ``M_phi phi'' = S^-T (tau - F_d q') - c - G_phi``: ``S^-T`` is a difference of
    neighbours, ``M_phi`` has the constant diagonal ``a`` and ``b_kl cos(phi_l - phi_k)``
    off it, and ``q''`` is the difference of the ``phi''``. ``M_phi`` is symmetric
    positive definite (a kinetic energy); a Cholesky solve written entry by entry.
    """
    dph2, dph = [], dq[0]
    for k in range(n):
        if k:
            dph = dph + dq[k]
        dph2.append(dph * dph)
    x = [[None] * n for _ in range(n)]
    cor = [0.0] * n
    for k in range(n):
        x[k][k] = a[k]
        for l in range(k + 1, n):
            cos, sin = rel[k][l]
            bkl = b[k][l]
            x[l][k] = bkl * cos
            bs = bkl * sin
            cor[k] = cor[k] - bs * dph2[l]          # b_kl sin(phi_k - phi_l) phi_l'^2
            cor[l] = cor[l] + bs * dph2[k]
    force = [tau[j] - fd[j] * dq[j] if friction else tau[j] for j in range(n)]
    rhs = [None] * n
    for k in range(n):
        r = force[k] - force[k + 1] if k + 1 < n else force[k]
        r = r - cor[k]
        if gravity:
            r = r - g * c[k] * absolute[k][0]
        rhs[k] = r
    # Cholesky M_phi = L L^T (lower triangle), then two substitutions
    low = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            acc = x[i][j]
            for k in range(j):
                acc = acc - low[i][k] * low[j][k]
            low[i][j] = sqrt(acc) if i == j else acc / low[j][j]
    y = [None] * n
    for i in range(n):
        acc = rhs[i]
        for k in range(i):
            acc = acc - low[i][k] * y[k]
        y[i] = acc / low[i][i]
    ddphi = [None] * n
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc = acc - low[k][i] * ddphi[k]
        ddphi[i] = acc / low[i][i]
    return ddphi


class PlanarArm(RobotModel):
    """A planar n-link arm; all methods are batched over leading dimensions."""

    def __init__(
        self,
        inertia: np.ndarray,
        coupling: np.ndarray,
        link_lengths: np.ndarray,
        gravity: np.ndarray | None = None,
        friction: np.ndarray | None = None,
        g: float = 9.81,
        base: np.ndarray | None = None,
        backend: str | None = None,
    ) -> None:
        a = np.asarray(inertia, dtype=float)
        n = a.shape[-1]
        b = np.asarray(coupling, dtype=float)
        if b.shape[-2:] != (n, n):
            raise ValueError(f"coupling must be (..., {n}, {n}), got {b.shape}")
        self.n = n
        self.state_dim = 2 * n
        self.input_dim = n
        self.state_names = tuple(f"q{k + 1}" for k in range(n)) + tuple(
            f"dq{k + 1}" for k in range(n))
        self.input_names = tuple(f"tau{k + 1}" for k in range(n))
        self.a = a
        self.b = np.triu(b, 1)  # only k < l is used
        self.lengths = np.asarray(link_lengths, dtype=float)
        self.c = np.zeros_like(a) if gravity is None else np.asarray(gravity, dtype=float)
        self.fd = np.zeros_like(a) if friction is None else np.asarray(friction, dtype=float)
        self.g = float(g)
        self.base = np.zeros(2) if base is None else np.asarray(base, dtype=float)
        self.S = np.tril(np.ones((n, n)))
        # terms the plane-wise dynamics can leave out (a horizontal arm, no friction)
        self._gravity = bool(np.any(self.c != 0))
        self._friction = bool(np.any(self.fd != 0))
        #: the kernels of :meth:`forward_dynamics`: ``"numpy"`` or ``"numba"``
        #: (:func:`mrenvs.robots.kernels.kernel_backend`: the argument, else ``$MRENVS_KERNELS``)
        self.backend = kernel_backend(backend)

    # ---- dynamics ----------------------------------------------------------
    def _phi(self, q: np.ndarray) -> np.ndarray:
        """Absolute link angles ``phi_k = q_1 + ... + q_k`` (the additions of ``np.cumsum``,
        written out: NumPy scans a short last axis row by row)."""
        phi = np.array(q, dtype=float)
        for k in range(1, phi.shape[-1]):
            phi[..., k] += phi[..., k - 1]
        return phi

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q) = S^T M_phi S``, shape ``(..., n, n)`` (textbook form: :func:`reference_mass_matrix`)."""
        if self.n == 2:  # closed form (eq. 53), without the general path's (n, n) matmuls
            a1, a2, bc = self.a[..., 0], self.a[..., 1], self.b[..., 0, 1] * np.cos(q[..., 1])
            m12 = a2 + bc
            m11 = a1 + m12 + bc
            m22 = np.broadcast_to(a2, m11.shape)
            return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)
        phi = self._phi(q)
        rel = phi[..., None, :] - phi[..., :, None]  # phi_l - phi_k
        upper = self.b * np.cos(rel)
        m_phi = upper + np.swapaxes(upper, -1, -2)
        idx = np.arange(self.n)
        m_phi[..., idx, idx] = self.a
        return self.S.T @ m_phi @ self.S

    def mass_matrix_gradient(self, q: np.ndarray) -> np.ndarray:
        """``dM/dq_m`` for every joint ``m``, shape ``(..., n, n, n)`` (index ``m`` first;
        textbook form: :func:`reference_mass_matrix_gradient`)."""
        phi = self._phi(q)
        rel = phi[..., None, :] - phi[..., :, None]  # phi_l - phi_k
        ds = -self.b * np.sin(rel)  # d M_phi[k, l] / d(phi_l - phi_k), k < l
        # d(phi_l - phi_k)/dq_m = S[l, m] - S[k, m]
        dphase = self.S[None, :, :] - self.S[:, None, :]  # [k, l, m]
        d_upper = ds[..., None] * dphase  # (..., k, l, m)
        d_mphi = d_upper + np.swapaxes(d_upper, -2, -3)
        d_mphi = np.moveaxis(d_mphi, -1, -3)  # (..., m, k, l)
        return self.S.T @ d_mphi @ self.S

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Christoffel-form ``C(q, q')``, shape ``(..., n, n)``:
        ``C_ij = 1/2 sum_m (dM_ij/dq_m + dM_im/dq_j - dM_jm/dq_i) q'_m`` (:func:`reference_coriolis`)."""
        d = self.mass_matrix_gradient(q)
        t1 = np.einsum("...mij,...m->...ij", d, dq)
        t2 = np.einsum("...jim,...m->...ij", d, dq)
        t3 = np.einsum("...ijm,...m->...ij", d, dq)
        return 0.5 * (t1 + t2 - t3)

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """``G(q) = S^T [g c_k cos(phi_k)]``, shape ``(..., n)`` (:func:`reference_gravity_torque`)."""
        if self.n == 2:
            g2 = self.g * self.c[..., 1] * np.cos(q[..., 0] + q[..., 1])
            return np.stack([self.g * self.c[..., 0] * np.cos(q[..., 0]) + g2, g2], -1)
        return (self.g * self.c * np.cos(self._phi(q))) @ self.S

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """``M(q) ddq + C(q, dq) dq + F_d dq + G(q)``."""
        m = self.mass_matrix(q)
        c = self.coriolis(q, dq)
        return ((m @ ddq[..., None]) + (c @ dq[..., None]))[..., 0] + self.fd * dq \
            + self.gravity_torque(q)

    def derivative(self, state: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        n = self.n
        q, dq = state[..., :n], state[..., n:]
        shape = state.shape if inputs.shape == state.shape[:-1] + (n,) else np.broadcast_shapes(
            state.shape, inputs.shape[:-1] + (2 * n,))
        out = np.empty(shape)
        out[..., :n] = dq
        self.forward_dynamics(q, dq, inputs, out=out[..., n:])
        return out

    def coriolis_vector(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``C(q, q') q'`` without forming ``C``, shape ``(..., n)`` (equal to
        ``coriolis(q, dq) @ dq`` to rounding, without the ``(n, n, n)`` gradient).

        From the lumped chain energy, in absolute angles ``phi = S q`` the velocity
        product term is ``c_k = sum_l b_kl sin(phi_k - phi_l) phi_l'^2`` (``b`` made
        symmetric), and joint torques are ``S^T c``.
        """
        if self.n == 2:  # [-h q2' (2 q1' + q2'), h q1'^2], h = b12 sin q2
            h = self.b[..., 0, 1] * np.sin(q[..., 1])
            return np.stack([-h * dq[..., 1] * (2 * dq[..., 0] + dq[..., 1]), h * dq[..., 0] ** 2], -1)
        phi = self._phi(q)
        dphi = self._phi(dq)
        b = self.b + np.swapaxes(self.b, -1, -2)
        rel = phi[..., :, None] - phi[..., None, :]  # phi_k - phi_l
        c = (b * np.sin(rel) * (dphi**2)[..., None, :]).sum(-1)
        return c @ self.S

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                         out: np.ndarray | None = None) -> np.ndarray:
        """``q'' = M(q)^-1 (tau - C(q, q') q' - F_d q' - G(q))``, shape ``(..., n)``; the
        fast path of :meth:`derivative` (closed-form inverse for ``n = 2``). ``out``: an
        array of that shape to write into (e.g. the acceleration half of a state derivative).
        Textbook form: :func:`reference_forward_dynamics` (a LAPACK solve of ``M``); with
        ``backend="numba"`` the compiled form of the same operations (:mod:`.kernels`). A
        batch of at most :data:`SCALAR_ROWS` arms runs the same operations arm by arm on
        Python floats (:meth:`_forward_dynamics_rows`, the same bits)."""
        if self.backend == "numba" and self.n >= 2:
            return self._forward_dynamics_compiled(q, dq, tau, out)
        if self.n >= 2 and self._batch_rows(q, dq, tau) <= SCALAR_ROWS:
            try:
                return self._forward_dynamics_rows(q, dq, tau, out)
            except (ZeroDivisionError, ValueError):
                pass  # a zero pivot or a negative root (a degenerate arm): IEEE's inf/NaN on planes
        if self.n > 2:
            return self._forward_dynamics_planes(q, dq, tau, out)
        if self.n == 2:
            result = self._forward_dynamics_two_link(q, dq, tau)
        else:  # a single link
            rhs = tau - self.coriolis_vector(q, dq) - self.fd * dq - self.gravity_torque(q)
            result = np.linalg.solve(self.mass_matrix(q), rhs[..., None])[..., 0]
        if out is None:
            return result
        out[...] = result
        return out

    def _batch_shape(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> tuple[int, ...]:
        """The batch shape of ``q, dq, tau`` and the parameters (kept per input shapes)."""
        key = (q.shape, dq.shape, tau.shape, self.a.shape, self.b.shape, self.c.shape, self.fd.shape)
        cache = self.__dict__.setdefault("_batch_cache", {})
        batch = cache.get(key)
        if batch is None:
            batch = np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], tau.shape[:-1], self.a.shape[:-1],
                                        self.b.shape[:-2], self.c.shape[:-1], self.fd.shape[:-1])
            if len(cache) >= 8:
                cache.clear()
            cache[key] = batch
        return batch

    def _batch_rows(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> int:
        return math.prod(self._batch_shape(q, dq, tau))

    def _forward_dynamics_two_link(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The closed forms of :meth:`mass_matrix`, :meth:`coriolis_vector` and
        :meth:`gravity_torque` for two links (eq. 53) and the 2 x 2 inverse, on scalar planes
        (without stacking and re-slicing; :func:`_two_link_accelerations`); the four
        trigonometric values from two :func:`~mrenvs.core.trig.cos_sin` calls and
        ``cos(q1 + q2)`` by addition."""
        # the parameters as contiguous planes of the batch (see _forward_dynamics_planes)
        a, b, c, fd = self._parameter_planes(q, dq, tau)
        cos2, sin2 = cos_sin(q[..., 1])
        cos1, sin1 = cos_sin(q[..., 0]) if self._gravity else (None, None)
        dd1, dd2 = _two_link_accelerations(
            a[0], a[1], b[0][1], c[0], c[1], fd[0], fd[1], self.g, self._gravity, self._friction,
            dq[..., 0], dq[..., 1], tau[..., 0], tau[..., 1], cos1, sin1, cos2, sin2)
        out = np.empty(np.broadcast_shapes(dd1.shape, dd2.shape) + (2,))
        out[..., 0] = dd1
        out[..., 1] = dd2
        return out

    def _forward_dynamics_planes(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                                 out: np.ndarray | None = None) -> np.ndarray:
        """:meth:`forward_dynamics` on scalar planes ``(...,)`` of the batch, solved in
        absolute link angles ``phi = S q`` (``n`` is small; batched LAPACK ``solve`` and
        ``(n, n)`` matmuls run matrix by matrix in NumPy, this runs batch-wide;
        :func:`_chain_accelerations`)."""
        n = self.n
        # the parameters as contiguous planes of the batch shape: one of shape (N,) read
        # against (E, N) makes NumPy loop over the short last axis row by row (several
        # times slower); the same elementwise operations on planes round identically
        a, b, c, fd = self._parameter_planes(q, dq, tau)
        rel, absolute = _link_trig(n, self._gravity, self._angle_trig(q))
        ddphi = _chain_accelerations(n, a, b, c, fd, self.g, self._gravity, self._friction,
                                     [dq[..., k] for k in range(n)], [tau[..., k] for k in range(n)],
                                     rel, absolute, np.sqrt)
        if out is None:
            out = np.empty(np.broadcast_shapes(*(v.shape for v in ddphi)) + (n,))
        out[..., 0] = ddphi[0]
        for k in range(1, n):
            np.subtract(ddphi[k], ddphi[k - 1], out=out[..., k])
        return out

    def _forward_dynamics_rows(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                               out: np.ndarray | None = None) -> np.ndarray:
        """:meth:`forward_dynamics` for a small batch: the cosines and sines by one
        :func:`~mrenvs.core.trig.cos_sin` of the angles the plane path takes them of (the
        joint angles, or with gravity and more than two links the absolute ones; elementwise,
        so each the value of the plane path), then :func:`_two_link_accelerations` or
        :func:`_link_trig` and :func:`_chain_accelerations` arm by arm on Python floats.
        IEEE arithmetic rounds a Python float's ``+ - * /`` and ``math.sqrt`` exactly as
        NumPy's elementwise loops, so every row has the bits of the plane path
        (tests/test_fast_paths.py); an arm costs some thirty (two links) or a hundred (three)
        float operations instead of as many NumPy calls over the whole (tiny) batch."""
        n = self.n
        batch = self._batch_shape(q, dq, tau)
        columns, rows = self._parameter_scalars(batch)
        shape = batch + (n,)

        def floats(v: np.ndarray) -> list[float]:
            return (v if v.shape == shape else np.broadcast_to(v, shape)).ravel().tolist()

        cos, sin = (floats(v) for v in cos_sin(self._phi(q) if self._gravity and n > 2 else q))
        dq_, tau_ = floats(dq), floats(tau)
        g, gravity, friction = self.g, self._gravity, self._friction
        if n == 2:
            a, b, c, fd = columns
            result = [_two_link_accelerations(a1, a2, b12, c1, c2, fd1, fd2, g, gravity, friction,
                                              dq1, dq2, tau1, tau2, cos1, sin1, cos2, sin2)
                      for a1, a2, b12, c1, c2, fd1, fd2, dq1, dq2, tau1, tau2, cos1, sin1, cos2, sin2 in zip(
                          a[0], a[1], b[0][1], c[0], c[1], fd[0], fd[1], dq_[0::2], dq_[1::2], tau_[0::2],
                          tau_[1::2], cos[0::2], sin[0::2], cos[1::2], sin[1::2])]
        else:
            result = []
            for r, (a, b, c, fd) in enumerate(rows):
                lo, hi = r * n, (r + 1) * n
                rel, absolute = _link_trig(n, gravity, list(zip(cos[lo:hi], sin[lo:hi])))
                ddphi = _chain_accelerations(n, a, b, c, fd, g, gravity, friction, dq_[lo:hi], tau_[lo:hi],
                                             rel, absolute, math.sqrt)
                result.append([ddphi[0]] + [ddphi[k] - ddphi[k - 1] for k in range(1, n)])
        array = np.array(result, dtype=float).reshape(shape)
        if out is None:
            return array
        out[...] = array
        return out

    def _angle_trig(self, q: np.ndarray) -> list:
        """``(cos, sin)`` of the angles the dynamics need, one :func:`~mrenvs.core.trig.cos_sin`
        each: of the absolute angles ``phi_k`` with gravity, else of the joint angles
        ``q_2..q_n`` (None in place of ``q_1``, and of ``q_1`` for two links without
        gravity); :func:`_link_trig` combines them."""
        n = self.n
        if n == 2:
            return [cos_sin(q[..., 0]) if self._gravity else None, cos_sin(q[..., 1])]
        if self._gravity:
            phi = self._phi(q)
            return [cos_sin(phi[..., k]) for k in range(n)]
        return [None] + [cos_sin(q[..., k]) for k in range(1, n)]

    def _forward_dynamics_compiled(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                                   out: np.ndarray | None = None) -> np.ndarray:
        """:meth:`forward_dynamics` by the numba kernels of :mod:`._numba_arm`, on the batch
        flattened to rows (the parameters broadcast to the rows once per batch shape)."""
        n = self.n
        batch = np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], tau.shape[:-1], self.a.shape[:-1],
                                    self.b.shape[:-2], self.c.shape[:-1], self.fd.shape[:-1])
        a, b, c, fd = self._parameter_rows(batch)

        def rows(v: np.ndarray) -> np.ndarray:
            # C-contiguous float rows (a view of a contiguous batch, else one copy): one
            # array type, so each kernel compiles once
            v = np.asarray(v, dtype=float)
            if v.shape[:-1] != batch:
                v = np.broadcast_to(v, batch + (n,))
            return np.ascontiguousarray(v.reshape(-1, n))

        # the tangents of the half angles by NumPy's own (vectorised) tan, of the same angles
        # as the NumPy path: the joint angles, or the absolute ones with gravity
        half = 0.5 * (self._phi(q) if self._gravity and n > 2 else q)
        np.tan(half, out=half)
        result = np.empty(batch + (n,))
        kernels = numba_arm()
        kernel = kernels.forward_dynamics_two_link if n == 2 else kernels.forward_dynamics_chain
        kernel(rows(half), rows(dq), rows(tau), a, b, c, fd, self.g, self._gravity, self._friction,
               result.reshape(-1, n))
        if out is None:
            return result
        out[...] = result
        return out

    def integrate_held(self, state: np.ndarray, tau: np.ndarray, dt: float, substeps: int = 1) -> np.ndarray:
        """The state ``(..., 2n)`` after ``dt`` under the torque ``tau (..., n)`` held over it:
        ``substeps`` classical RK4 steps of :meth:`derivative`
        (:func:`~mrenvs.core.integrator.integrate`). With ``backend="numba"``, each RK4 stage
        is one compiled call (:func:`._numba_arm.rk4_stage_arm`: the slope and the stage's
        combination, the same operations in the same order) after NumPy's ``tan`` of its half
        angles, so the result has the bits of the NumPy form."""
        if self.backend != "numba" or self.n < 2:
            return integrate(lambda t, x: {"s": self.derivative(x["s"], tau)}, 0.0, {"s": state}, dt,
                             substeps)["s"]
        n = self.n
        batch = self._batch_shape(state[..., :n], state[..., n:], tau)
        a, b, c, fd = self._parameter_rows(batch)

        def rows(v: np.ndarray, width: int) -> np.ndarray:
            # C-contiguous float rows (the usual case: the batch itself, no copy)
            if v.shape != batch + (width,):
                v = np.broadcast_to(v, batch + (width,))
            return np.ascontiguousarray(v, dtype=float).reshape(-1, width)

        x, torque = rows(state, 2 * n), rows(tau, n)
        if n == 3 and not self._gravity:
            return self._integrate_three_link(x, torque, dt, substeps, batch).reshape(batch + (2 * n,))
        kernel = numba_arm().rk4_stage_arm
        h = dt / substeps
        coefs = (0.5 * h, 0.5 * h, h, 0.0)
        slopes = np.empty((3,) + x.shape)
        velocity, acceleration = np.empty(torque.shape), np.empty(torque.shape)  # the kernel's scratch
        stage_a, stage_b = np.empty_like(x), np.empty_like(x)
        carry = None  # the state between substeps (never the caller's array)
        for j in range(substeps):
            xs = x
            for stage in range(4):
                # the tangents of the half angles the NumPy path takes (PlanarArm._angle_trig)
                q = xs[:, :n]
                half = 0.5 * (self._phi(q) if self._gravity and n > 2 else q)
                np.tan(half, out=half)
                # stages 0-2 alternate between two scratch states; the last writes the step's
                # result: a new array for the period's, else the carried state (in place: each
                # entry is read just before it is written)
                if stage < 3:
                    out = stage_a if stage % 2 == 0 else stage_b
                elif j == substeps - 1:
                    out = np.empty_like(x)
                else:
                    carry = np.empty_like(x) if carry is None else carry
                    out = carry
                kernel(stage, coefs[stage], h / 6.0, x, xs, half, torque, a, b, c, fd, self.g, self._gravity,
                       self._friction, slopes, out, velocity, acceleration)
                xs = out
            x = xs
        return x.reshape(batch + (2 * n,))

    def _integrate_three_link(self, x: np.ndarray, torque: np.ndarray, dt: float, substeps: int,
                              batch: tuple[int, ...]) -> np.ndarray:
        """:meth:`integrate_held` of three links without gravity on the rows ``x (B, 6)`` of
        ``batch``: each RK4 stage one call of :func:`._numba_arm.rk4_stage_three_link`, which
        also writes the half joint angles of its result; NumPy's ``tan`` of them in place
        between the calls (the same operations as the general stages, so the same bits)."""
        kernel = numba_arm().rk4_stage_three_link
        params = self._three_link_parameters(batch)
        h = dt / substeps
        coefs = (0.5 * h, 0.5 * h, h, 0.0)
        slopes = np.empty((3, 6, x.shape[0]))
        stage_a, stage_b = np.empty_like(x), np.empty_like(x)
        half = np.multiply(x[:, 1:3], 0.5)  # q_2 / 2, q_3 / 2 (PlanarArm._angle_trig)
        result = np.empty_like(x)  # every substep's result (in place: each row is read before it is written)
        xs = x
        for _ in range(substeps):
            for stage in range(4):
                np.tan(half, out=half)
                out = (stage_a, stage_b, stage_a, result)[stage]
                kernel(stage, coefs[stage], h / 6.0, x, xs, half, torque, params, self._friction, slopes, out,
                       half)
                xs = out
            x = result
        return result

    def _three_link_parameters(self, batch: tuple[int, ...]) -> np.ndarray:
        """``a_1..3, b_12, b_13, b_23, fd_1..3`` per parameter row ``(P, 9)``, row ``r`` of the
        batch's rows reading row ``r mod P``: ``P`` the arms of the parameters' own batch
        shape when ``batch`` ends with it (one arm per agent, the same for every env: a few
        rows read from cache, not ``B``), else every row of ``batch`` (kept, like
        :meth:`_parameter_rows`)."""
        params = (self.a, self.b, self.fd)
        hit = self.__dict__.get("_three_link_cache")
        if hit is not None and hit[0] == batch and all(x is y for x, y in zip(hit[1], params)):
            return hit[2]
        own = np.broadcast_shapes(self.a.shape[:-1], self.b.shape[:-2], self.fd.shape[:-1])
        lead = own if batch[len(batch) - len(own):] == own else batch
        b = np.broadcast_to(self.b, lead + (3, 3))
        table = np.concatenate([np.broadcast_to(self.a, lead + (3,)), b[..., 0, 1:], b[..., 1, 2:],
                                np.broadcast_to(self.fd, lead + (3,))], axis=-1)
        table = np.ascontiguousarray(table.reshape(-1, 9), dtype=float)
        self._three_link_cache = (batch, params, table)
        return table

    def parameter_rows(self, batch: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """``a, b, c, fd`` broadcast to the rows of ``batch``, ``(B, n)`` and ``(B, n, n)``
        (for compiled kernels; kept for a few batch shapes)."""
        return self._parameter_rows(batch)

    def _parameter_rows(self, batch: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """``a, b, c, fd`` broadcast to the rows of ``batch``, ``(B, n)`` and ``(B, n, n)``,
        contiguous; kept for a few batch shapes (like :meth:`_parameter_planes`)."""
        params = (self.a, self.b, self.c, self.fd)
        cache = self.__dict__.setdefault("_rows_cache", {})
        hit = cache.get(batch)
        if hit is not None and all(x is y for x, y in zip(hit[0], params)):
            return hit[1]
        rows = tuple(np.ascontiguousarray(np.broadcast_to(v, batch + v.shape[-k:])).reshape(
            (-1,) + v.shape[-k:]) for v, k in ((self.a, 1), (self.b, 2), (self.c, 1), (self.fd, 1)))
        if len(cache) >= 4:
            cache.clear()
        cache[batch] = (params, rows)
        return rows

    def _parameter_planes(self, q: np.ndarray, dq: np.ndarray,
                          tau: np.ndarray) -> tuple[list, list, list, list]:
        """``a[k]``, ``b[k][l]`` (``k < l``), ``c[k]``, ``fd[k]`` as contiguous planes of the
        batch shape of ``q, dq, tau`` and the parameters where they differ along the batch
        (one arm per agent), scalars where not; broadcast once per batch shape and kept (for
        a few shapes: a task and its expert may evaluate the model on different batches)."""
        params = (self.a, self.b, self.c, self.fd)
        batch = self._batch_shape(q, dq, tau)
        cache = self.__dict__.setdefault("_planes_cache", {})
        hit = cache.get(batch)
        if hit is not None and all(x is y for x, y in zip(hit[0], params)):
            return hit[1]
        n = self.n

        def plane(v: np.ndarray) -> np.ndarray:
            # a parameter shared by the whole batch stays a scalar (the fast broadcast)
            return v if v.ndim == 0 else np.array(np.broadcast_to(v, batch), order="C")

        planes = ([plane(self.a[..., k]) for k in range(n)],
                  [[plane(self.b[..., k, l]) if l > k else None for l in range(n)] for k in range(n)],
                  [plane(self.c[..., k]) for k in range(n)], [plane(self.fd[..., k]) for k in range(n)])
        if len(cache) >= 4:
            cache.clear()
        cache[batch] = (params, planes)
        return planes

    def _relative_trig(self, q: np.ndarray) -> tuple[list[dict], list | None]:
        """``(rel, absolute)`` of :func:`_link_trig` for the angles of ``q``."""
        return _link_trig(self.n, self._gravity, self._angle_trig(q))

    def _parameter_scalars(self, batch: tuple[int, ...]) -> tuple[tuple, list]:
        """``(columns, rows)``: ``a[k]``, ``b[k][l]`` (``k < l``), ``c[k]``, ``fd[k]`` as lists
        of Python floats, one per row of ``batch``, and the same per row (kept for a few
        shapes, like :meth:`_parameter_planes`)."""
        params = (self.a, self.b, self.c, self.fd)
        cache = self.__dict__.setdefault("_scalars_cache", {})
        hit = cache.get(batch)
        if hit is not None and all(x is y for x, y in zip(hit[0], params)):
            return hit[1]
        n = self.n

        def floats(v: np.ndarray) -> list[float]:
            return np.broadcast_to(v, batch).ravel().tolist()

        a = [floats(self.a[..., k]) for k in range(n)]
        b = [[floats(self.b[..., k, l]) if l > k else None for l in range(n)] for k in range(n)]
        c = [floats(self.c[..., k]) for k in range(n)]
        fd = [floats(self.fd[..., k]) for k in range(n)]
        # the same, arm by arm: (a[k], b[k][l], c[k], fd[k]) of each row
        rows = [([v[r] for v in a], [[None if v is None else v[r] for v in row] for row in b],
                 [v[r] for v in c], [v[r] for v in fd]) for r in range(math.prod(batch))]
        scalars = ((a, b, c, fd), rows)
        if len(cache) >= 4:
            cache.clear()
        cache[batch] = (params, scalars)
        return scalars

    # ---- linear parameterization (same values as inverse_dynamics) ------------------
    def parameter_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Index arrays ``(k, l)``, ``k < l``, of the coupling parameters (row-major)."""
        return np.triu_indices(self.n, 1)

    def parameters(self) -> np.ndarray:
        """The arm's parameter vector in the order of :meth:`regressor`, ``(..., p)``:
        ``[a_1..a_n, b_kl (k < l, row-major), fd_1..fd_n, c_1..c_n]``."""
        k, l = self.parameter_pairs()
        parts = (self.a, self.b[..., k, l], self.fd, self.c)
        lead = np.broadcast_shapes(*(v.shape[:-1] for v in parts))
        return np.concatenate([np.broadcast_to(v, lead + v.shape[-1:]) for v in parts], axis=-1)

    def regressor(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """``Y(q, q', q'')`` with ``Y @ parameters() = inverse_dynamics(q, q', q'')``,
        shape ``(..., n, p)``, ``p = 2n + n(n-1)/2 + n`` (order of :meth:`parameters`;
        the model is linear in them).

        Column by column on planes of the batch: the same products as the plain form
        (:func:`reference_regressor`, which multiplies by the rows of ``S`` with short
        broadcast axes) in the same order, so the same bits; each entry of ``S`` and of the
        identity is a scalar factor of a whole plane, and the cosines and sines are taken of
        the same arrays as there."""
        n = self.n
        k, l = self.parameter_pairs()
        st = self.S.tolist()  # Python floats: exact 0.0 and 1.0, products as NumPy's
        eye = np.eye(n).tolist()
        phi, dphi, ddphi = self._phi(q), self._phi(dq), self._phi(ddq)
        rel = phi[..., l] - phi[..., k]
        cos, sin = np.cos(rel), np.sin(rel)
        cos_phi = self.g * np.cos(phi)
        dphi_sq = dphi ** 2
        pairs = len(k)
        p = 2 * n + pairs + n
        out = np.empty(np.broadcast_shapes(phi.shape, dphi.shape, ddphi.shape)[:-1] + (n, p),
                       dtype=np.result_type(phi, dphi, ddphi, cos))
        for j in range(n):
            row = out[..., j, :]
            for a in range(n):                      # col_a[k, j] = S[k, j] ddphi_k
                np.multiply(st[a][j], ddphi[..., a], out=row[..., a])
            for c, (kc, lc) in enumerate(zip(k.tolist(), l.tolist())):
                acc = st[kc][j] * ddphi[..., lc] + st[lc][j] * ddphi[..., kc]
                np.multiply(cos[..., c], acc, out=row[..., n + c])
                row[..., n + c] += sin[..., c] * (st[lc][j] * dphi_sq[..., kc] - st[kc][j] * dphi_sq[..., lc])
            for f in range(n):                      # col_f[i, j] = dq_i eye[i, j]
                np.multiply(dq[..., f], eye[f][j], out=row[..., n + pairs + f])
            for m in range(n):                      # col_c[k, j] = (g cos phi_k) S[k, j]
                np.multiply(cos_phi[..., m], st[m][j], out=row[..., 2 * n + pairs + m])
        return out

    def regressor_planes(self, q: np.ndarray, dq: np.ndarray,
                         ddq: np.ndarray) -> list[list[np.ndarray | None]]:
        """:meth:`regressor` as ``n`` rows of ``p`` contiguous planes of the batch, ``None`` for
        an entry that is zero by the structure of ``S`` and the identity (for every finite
        input): each entry the same products as :meth:`regressor`'s, so the same bits, without
        the strided writes of one ``(..., n, p)`` array or the products with zero."""
        n = self.n
        k, l = self.parameter_pairs()
        st = self.S.tolist()
        phi, dphi, ddphi = self._phi(q), self._phi(dq), self._phi(ddq)
        rel = phi[..., l] - phi[..., k]
        cos, sin = np.cos(rel), np.sin(rel)
        cos_phi = self.g * np.cos(phi)
        dphi_sq = dphi ** 2
        pairs = list(zip(k.tolist(), l.tolist()))
        rows = []
        for j in range(n):
            row: list[np.ndarray | None] = [st[a][j] * ddphi[..., a] if st[a][j] else None for a in range(n)]
            for c, (kc, lc) in enumerate(pairs):
                sk, sl = st[kc][j], st[lc][j]
                if not (sk or sl):
                    row.append(None)
                    continue
                acc = sk * ddphi[..., lc] + sl * ddphi[..., kc]
                entry = cos[..., c] * acc
                entry += sin[..., c] * (sl * dphi_sq[..., kc] - sk * dphi_sq[..., lc])
                row.append(entry)
            row += [dq[..., f] * 1.0 if f == j else None for f in range(n)]
            row += [cos_phi[..., m] * st[m][j] if st[m][j] else None for m in range(n)]
            rows.append(row)
        return rows

    # ---- kinematics ----------------------------------------------------------
    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Base, every joint and the end-effector, shape ``(..., n + 1, 2)``."""
        phi = self._phi(q)
        seg = self.lengths * np.stack([np.cos(phi), np.sin(phi)], axis=-1).swapaxes(-1, -2)
        pts = np.cumsum(seg.swapaxes(-1, -2), axis=-2) + self.base
        base = np.broadcast_to(self.base, pts[..., :1, :].shape)
        return np.concatenate([base, pts], axis=-2)

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """End-effector position ``(..., 2)``."""
        phi = self._phi(q)
        return self.base + np.stack(
            [(self.lengths * np.cos(phi)).sum(-1), (self.lengths * np.sin(phi)).sum(-1)], axis=-1)

    def position(self, state: np.ndarray) -> np.ndarray:
        return self.forward_kinematics(state[..., : self.n])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """End-effector Jacobian ``(..., 2, n)``: column j sums links j..n
        (:func:`reference_jacobian`; the trigonometry from one tangent, the sums in place)."""
        cos, sin = cos_sin(self._phi(q))
        jac = np.empty(q.shape[:-1] + (2, self.n))
        np.multiply(sin, -self.lengths, out=jac[..., 0, :])
        np.multiply(cos, self.lengths, out=jac[..., 1, :])
        # suffix sums, last link first: d x / d q_j = sum_{k >= j} d x / d phi_k
        for j in range(self.n - 2, -1, -1):
            jac[..., j] += jac[..., j + 1]
        return jac

    def jacobian_dot(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``J'(q, q')``, shape ``(..., 2, n)`` (:func:`reference_jacobian_dot`)."""
        phi = self._phi(q)
        dphi = self._phi(dq)
        lx = -self.lengths * np.cos(phi) * dphi
        ly = -self.lengths * np.sin(phi) * dphi
        jx = np.flip(np.cumsum(np.flip(lx, -1), -1), -1)
        jy = np.flip(np.cumsum(np.flip(ly, -1), -1), -1)
        return np.stack([jx, jy], axis=-2)


# ---- the textbook forms (tests/test_robots.py checks the methods above against them) -------
# Lagrange's equations of the chain energy of the module docs, written entry by entry with
# np.cos/np.sin and plain loops over the joint indices (0-based: phi_k depends on q_i iff
# i <= k). They apply to every PlanarArm; the methods agree with them to rounding.
def reference_link_angles(q: np.ndarray) -> np.ndarray:
    """``phi_k = q_1 + ... + q_k`` (absolute link angles), as ``np.cumsum``."""
    return np.cumsum(q, axis=-1)


def _coupling_weight(i: int, j: int, k: int, l: int) -> int:
    """``d^2 (phi_k' phi_l') / dq_i' dq_j' = [i <= k][j <= l] + [j <= k][i <= l]``."""
    return int(i <= k and j <= l) + int(j <= k and i <= l)


def reference_mass_matrix(arm: PlanarArm, q: np.ndarray) -> np.ndarray:
    """``M_ij(q) = d^2 T / dq_i' dq_j'`` of ``T = 1/2 sum_k a_k phi_k'^2 + sum_{k<l} b_kl
    cos(phi_l - phi_k) phi_k' phi_l'``::

        M_ij = sum_{k >= max(i, j)} a_k + sum_{k<l} b_kl cos(phi_l - phi_k) ([i<=k][j<=l] + [j<=k][i<=l])
    """
    n, phi = arm.n, reference_link_angles(q)
    m = np.zeros(np.broadcast_shapes(q.shape[:-1], arm.a.shape[:-1]) + (n, n))
    for i in range(n):
        for j in range(n):
            for k in range(max(i, j), n):
                m[..., i, j] += arm.a[..., k]
            for k in range(n):
                for l in range(k + 1, n):
                    if weight := _coupling_weight(i, j, k, l):
                        m[..., i, j] += weight * arm.b[..., k, l] * np.cos(phi[..., l] - phi[..., k])
    return m


def reference_mass_matrix_gradient(arm: PlanarArm, q: np.ndarray) -> np.ndarray:
    """``dM_ij / dq_m``, shape ``(..., n, n, n)`` (index ``m`` first): only the couplings
    depend on ``q``, and ``d(phi_l - phi_k) / dq_m = 1`` for ``k < m <= l`` (else 0)::

        dM_ij/dq_m = -sum_{k < m <= l} b_kl sin(phi_l - phi_k) ([i<=k][j<=l] + [j<=k][i<=l])
    """
    n, phi = arm.n, reference_link_angles(q)
    d = np.zeros(np.broadcast_shapes(q.shape[:-1], arm.b.shape[:-2]) + (n, n, n))
    for m in range(n):
        for i in range(n):
            for j in range(n):
                for k in range(m):
                    for l in range(m, n):
                        if weight := _coupling_weight(i, j, k, l):
                            d[..., m, i, j] -= weight * arm.b[..., k, l] * np.sin(phi[..., l] - phi[..., k])
    return d


def reference_coriolis(arm: PlanarArm, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """``C_ij = sum_m Gamma_ijm q'_m`` with the Christoffel symbols of the first kind
    ``Gamma_ijm = 1/2 (dM_ij/dq_m + dM_im/dq_j - dM_jm/dq_i)`` (then ``M' - 2C`` is skew)."""
    n, d = arm.n, reference_mass_matrix_gradient(arm, q)
    c = np.zeros(np.broadcast_shapes(d.shape[:-3], dq.shape[:-1]) + (n, n))
    for i in range(n):
        for j in range(n):
            for m in range(n):
                gamma = 0.5 * (d[..., m, i, j] + d[..., j, i, m] - d[..., i, j, m])
                c[..., i, j] += gamma * dq[..., m]
    return c


def reference_gravity_torque(arm: PlanarArm, q: np.ndarray) -> np.ndarray:
    """``G_i = dV/dq_i`` of ``V = g sum_k c_k sin(phi_k)``: ``G_i = g sum_{k >= i} c_k cos(phi_k)``."""
    n, phi = arm.n, reference_link_angles(q)
    g = np.zeros(np.broadcast_shapes(q.shape, arm.c.shape))
    for i in range(n):
        for k in range(i, n):
            g[..., i] += arm.g * arm.c[..., k] * np.cos(phi[..., k])
    return g


def reference_forward_dynamics(arm: PlanarArm, q: np.ndarray, dq: np.ndarray,
                               tau: np.ndarray) -> np.ndarray:
    """``q'' = M(q)^-1 (tau - C(q, q') q' - F_d q' - G(q))``, the Euler-Lagrange equation
    ``M q'' + C q' + F_d q' + G = tau`` solved by LAPACK."""
    bias = (reference_coriolis(arm, q, dq) @ dq[..., None])[..., 0] + arm.fd * dq \
        + reference_gravity_torque(arm, q)
    return np.linalg.solve(reference_mass_matrix(arm, q), (tau - bias)[..., None])[..., 0]


def reference_forward_kinematics(arm: PlanarArm, q: np.ndarray) -> np.ndarray:
    """End-effector ``p = base + sum_k l_k (cos phi_k, sin phi_k)``, ``(..., 2)``."""
    phi = reference_link_angles(q)
    p = np.zeros(np.broadcast_shapes(q.shape[:-1], arm.lengths.shape[:-1]) + (2,)) + arm.base
    for k in range(arm.n):
        p[..., 0] += arm.lengths[..., k] * np.cos(phi[..., k])
        p[..., 1] += arm.lengths[..., k] * np.sin(phi[..., k])
    return p


def reference_jacobian(arm: PlanarArm, q: np.ndarray) -> np.ndarray:
    """``J = dp/dq``, ``(..., 2, n)``: ``J[:, j] = sum_{k >= j} l_k (-sin phi_k, cos phi_k)``."""
    n, phi = arm.n, reference_link_angles(q)
    jac = np.zeros(np.broadcast_shapes(q.shape[:-1], arm.lengths.shape[:-1]) + (2, n))
    for j in range(n):
        for k in range(j, n):
            jac[..., 0, j] -= arm.lengths[..., k] * np.sin(phi[..., k])
            jac[..., 1, j] += arm.lengths[..., k] * np.cos(phi[..., k])
    return jac


def reference_jacobian_dot(arm: PlanarArm, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """``J' = dJ/dt``: ``J'[:, j] = -sum_{k >= j} l_k (cos phi_k, sin phi_k) phi_k'``."""
    n, phi, dphi = arm.n, reference_link_angles(q), reference_link_angles(dq)
    jd = np.zeros(np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], arm.lengths.shape[:-1]) + (2, n))
    for j in range(n):
        for k in range(j, n):
            jd[..., 0, j] -= arm.lengths[..., k] * np.cos(phi[..., k]) * dphi[..., k]
            jd[..., 1, j] -= arm.lengths[..., k] * np.sin(phi[..., k]) * dphi[..., k]
    return jd


def pseudo_inverse(jac: np.ndarray) -> np.ndarray:
    """Right pseudo-inverse ``J^+ = J^T (J J^T)^-1`` (full row rank), ``(..., n, 2)``."""
    jt = np.swapaxes(jac, -1, -2)
    return jt @ np.linalg.inv(jac @ jt)


def null_space_projector(jac: np.ndarray) -> np.ndarray:
    """``N = I - J^+ J``, shape ``(..., n, n)``; ``J N = 0``."""
    n = jac.shape[-1]
    return np.eye(n) - pseudo_inverse(jac) @ jac


def two_link_arm(m1: float = 0.96, m2: float = 1.15, l1: float = 1.0, l2: float = 0.95,
                 J1: float = 0.21, J2: float = 0.4, g: float = 9.81) -> PlanarArm:
    """The two-link arm of eq. 53 with Table 1's values (manipulator-consensus paper).

    ``G1`` is used as printed, ``(m1/2 + m2) g cos q1`` (the missing ``l1`` is 1 m).
    """
    return PlanarArm(
        inertia=np.array([J1 + m2 * l1**2, J2 + 0.25 * m2 * l2**2]),
        coupling=np.array([[0.0, 0.5 * m2 * l1 * l2], [0.0, 0.0]]),
        link_lengths=np.array([l1, l2]),
        gravity=np.array([0.5 * m1 + m2, 0.5 * m2 * l2]),
        g=g,
    )


def reference_regressor(arm: PlanarArm, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """The plain form of :meth:`PlanarArm.regressor`: its columns as products with the rows of
    ``S`` and the identity, concatenated."""
    k, l = arm.parameter_pairs()
    st = arm.S  # row k: d phi_k / dq
    phi, dphi, ddphi = arm._phi(q), arm._phi(dq), arm._phi(ddq)
    col_a = st * ddphi[..., :, None]                                   # (..., n, n): [k, j]
    rel = phi[..., l] - phi[..., k]
    cos, sin = np.cos(rel)[..., None], np.sin(rel)[..., None]
    col_b = cos * (st[k] * ddphi[..., l, None] + st[l] * ddphi[..., k, None]) \
        + sin * (st[l] * dphi[..., k, None] ** 2 - st[k] * dphi[..., l, None] ** 2)
    col_f = dq[..., :, None] * np.eye(arm.n)
    col_c = arm.g * np.cos(phi)[..., :, None] * st
    cols = np.concatenate([col_a, col_b, col_f, col_c], axis=-2)       # (..., p, n)
    return np.swapaxes(cols, -1, -2)
