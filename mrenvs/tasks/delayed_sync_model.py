"""The delayed_sync paper's data and models: the arms (eq. 1, M1-M3) and the filter (eqs. 3-5).

The equations and choices are explained in docs/tasks/delayed_sync.md. Everything here is a pure function of
the paper's numbers and the configuration; the task (:mod:`mrenvs.tasks.delayed_sync`) and the expert
(:mod:`baselines.delayed_sync`) share it. """

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..core.layout import Layout
from ..robots.arm import PlanarArm
from .stress_keys import plant_factor

# ---- docs/tasks/delayed_sync.md, "The paper's case", "State and dynamics" and "Departures from the paper"
# -----------------------------------------------------------
#: The dynamic parameters of one arm in the order of eq. M3: ``rho1..3``, ``theta1..3``
#: (kg m^2) and the viscous friction ``Jd1..3`` (N m s).
M3_PARAMETERS = Layout(("rho", 3), ("theta", 3), ("Jd", 3))
#: A row of Table I: the eq. M3 parameters, then the link lengths ``l1..3`` (m).
TABLE_I_ROW = Layout(("parameters", M3_PARAMETERS.width), ("link_lengths", 3))
#: Table I per robot (rows laid out by ``TABLE_I_ROW``).
TABLE_I = np.array([
    [0.4752, 0.12, 0.108, 1.2684, 0.3884, 0.045, 5.3, 2.4, 1.1, 0.2, 0.25, 0.25],
    [0.32, 0.0819, 0.0725, 0.8528, 0.2587, 0.0304, 4.6, 1.9, 0.8, 0.3, 0.3, 0.3],
    [0.5666, 0.1594, 0.1442, 1.4993, 0.485, 0.0626, 4.8, 1.6, 1.2, 0.25, 0.35, 0.25],
])
#: Robots 1-5 (4 and 5 of docs/tasks/delayed_sync.md, "Departures from the paper" reuse the data of robots 1
#: and 2).
ROBOT_DATA = TABLE_I[[0, 1, 2, 0, 1]]
BASES = np.array([(0.60, 0.50), (0.95, 0.55), (0.25, 0.55), (0.60, 1.30), (1.05, 0.95)])
#: The centre about which arms 6, 7, ... are rotated copies of arms 1-5 (module docs).
ROTATION_CENTER = np.array([0.6, 0.9])
Q0_DEG = np.array([(20, 90, 60), (20, 70, 70), (10, 50, 70), (-115, 70, 110), (-10, -95, -105)],
                  dtype=float)
ESTIMATE_ERROR = np.array([0.20, 0.30, 0.15, 0.25, 0.10])
#: Delay laws (T0, A, w) of the edges into arms 1..5 (docs/tasks/delayed_sync.md, "State and dynamics" and
#: "Departures from the paper").
DELAY_LAWS = np.array([(0.10, 0.06, 1.0), (0.12, 0.05, 0.5), (0.15, 0.14, 0.3),
                       (0.10, 0.06, 0.7), (0.13, 0.08, 0.4)])
#: Event thresholds of the summary (docs/tasks/delayed_sync.md, "Metrics"): the arms "meet" and "track" below
#: these (m).
MEET_DISTANCE = 0.05
TRACK_DISTANCE = 0.05
#: Sub-task ``g(q) = -2 s(q) 1``, ``s = S^T q`` (docs/tasks/delayed_sync.md, "The paper's case").
SUBTASK_S = np.array([0.5, -1.0, 1.0])
#: Columns of :meth:`PlanarArm.regressor` (order ``[a, b12, b13, b23, fd, c]``) that give
#: eq. M3's ``Y`` in the order ``[rho1, rho2, rho3, theta1, theta2, theta3, Jd1, Jd2, Jd3]``.
REGRESSOR_COLUMNS = np.array([3, 4, 5, 0, 1, 2, 6, 7, 8])


def arm_setup(n_agents: int) -> dict[str, np.ndarray]:
    """Per-arm data ``(N, ...)``: the eq. M3 ``parameters`` and ``link_lengths`` of Table I,
    ``bases``, ``q0`` (rad) and the estimate errors ``eps`` (task module docs).

    Arm ``k`` copies arm ``r = k mod 5`` rotated about the circle centre by
    ``beta = 2 pi m / ceil(N / 5)``, ``m = k // 5`` (``beta = 0`` for the first five).
    """
    k = np.arange(n_agents)
    r = k % 5
    m = k // 5
    beta = 2 * np.pi * m / math.ceil(n_agents / 5)
    rel = BASES[r] - ROTATION_CENTER
    c, s = np.cos(beta), np.sin(beta)
    bases = ROTATION_CENTER + np.stack([c * rel[:, 0] - s * rel[:, 1],
                                        s * rel[:, 0] + c * rel[:, 1]], -1)
    q0 = np.deg2rad(Q0_DEG[r])
    q0[:, 0] += beta
    row = TABLE_I_ROW.bind(ROBOT_DATA[r])
    return {"parameters": row.parameters.copy(), "link_lengths": row.link_lengths.copy(),
            "bases": bases, "q0": q0, "eps": ESTIMATE_ERROR[r]}


#: The plant parameters ``plant_scale`` may scale: ``mass`` (every inertial parameter of eq. M3,
#: ``rho`` and ``theta``: the masses and inertias of every link alike), ``friction`` (``Jd``),
#: ``length`` (the link lengths of the kinematics; the inertial parameters keep theirs).
PLANT_PARAMETERS = ("mass", "friction", "length")


def plant_model(config: Any, theta: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The simulated arms' parameter rows and link lengths: the nominal ones (the expert's,
    ``public.params``) scaled by ``config.plant_scale`` (:mod:`.stress_keys`)."""
    if config.plant_scale is None:
        return theta, lengths
    p = M3_PARAMETERS.bind(np.array(theta, dtype=float))
    mass = plant_factor(config, "mass")
    p.rho, p.theta, p.Jd = p.rho * mass, p.theta * mass, p.Jd * plant_factor(config, "friction")
    return p.array, lengths * plant_factor(config, "length")


def make_arm(theta: np.ndarray, lengths: np.ndarray, bases: np.ndarray | None = None) -> PlanarArm:
    """A batched :class:`PlanarArm` from parameter rows ``(..., 9)`` in the order of eq. M3
    (``a = theta``, ``b12 = rho1``, ``b13 = rho2``, ``b23 = rho3``; docs/tasks/delayed_sync.md, "Departures
    from the paper")."""
    p = M3_PARAMETERS.bind(np.asarray(theta, dtype=float))
    coupling = np.zeros(p.rho.shape[:-1] + (3, 3))
    coupling[..., 0, 1], coupling[..., 0, 2], coupling[..., 1, 2] = \
        p.rho[..., 0], p.rho[..., 1], p.rho[..., 2]
    return PlanarArm(inertia=p.theta, coupling=coupling, link_lengths=lengths, friction=p.Jd,
                     base=bases)


def filter_matrices(k1: float, k2: float, k3: float, alpha: float,
                    reading: str = "reconstructed") -> tuple[np.ndarray, np.ndarray, float]:
    """Continuous filter per task coordinate: ``w' = A_f w + B_f e``, ``r_f = w_0 - c e``
    with ``w = [p, e_f]`` (docs/tasks/delayed_sync.md, "State and dynamics"; ``reading="literal"``:
    docs/tasks/delayed_sync.md, "Departures from the paper"). Returns
    ``(A_f, B_f, c)``."""
    a1 = k1 + 1.0
    if reading == "reconstructed":
        c = a1
        c1 = a1**2 + alpha * a1 - a1 + k2                        # eq. 4
        af = np.array([[-(a1 + alpha), -1.0], [1.0, -k3]])       # eqs. 4, 5
    else:
        c = k1 + 2.0
        # docs/tasks/delayed_sync.md, "Departures from the paper"
        c1 = a1**2 + alpha * a1 + alpha + k2
        af = np.array([[-(a1 + alpha), 0.0], [1.0, -k3]])
    bf = np.array([c1, -c])                                       # e_f' = -k3 e_f + p - c e
    return af, bf, c


def zoh(af: np.ndarray, bf: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization ``A_d = e^(A_f h)``, ``B_d = A_f^-1 (A_d - I) B_f``."""
    from scipy.linalg import expm

    ad = expm(af * h)
    bd = np.linalg.solve(af, (ad - np.eye(2)) @ bf)
    return ad, bd


@dataclasses.dataclass(frozen=True)
class DelayedSyncParams:
    """Public parameters: what the paper's controller may know (docs/tasks/delayed_sync.md, "The paper's case"
    and "Observation, action, reward").

    ``theta_hat`` ``(N, 9)`` is the published (wrong) model in the order of eq. M3,
    ``[rho1, rho2, rho3, theta1, theta2, theta3, Jd1, Jd2, Jd3]``; link lengths and
    bases are exact. ``in_neighbour[i]`` is the arm whose delayed message arm ``i``
    receives (observation fields ``neighbour_e``, ``neighbour_r_f``). ``filter_reading``
    tells which filter the environment computes. The time steps are ``public.dt`` and
    ``public.step_dt`` (:class:`mrenvs.faces.parallel.PublicInfo`).
    """

    n_agents: int
    link_lengths: np.ndarray
    bases: np.ndarray
    theta_hat: np.ndarray
    estimate: str
    estimate_error: np.ndarray
    k1: float
    k2: float
    k3: float
    alpha: float
    subtask_vector: np.ndarray
    in_neighbour: np.ndarray
    filter_reading: str
    torque_limit: float
    center: np.ndarray
    radius: float
    omega: float
