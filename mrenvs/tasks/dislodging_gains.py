"""The paper's controller design data for dislodging: the gains of its Tables 3 and 6 and two functions its
control law is written with.

They are public parameters, like the exosystem matrices other tasks publish: the expert
(:mod:`baselines.dislodging`), the assignment starter and any other policy may read them.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class DislodgingGains:
    """Tables 3 / 6 (docs/tasks/dislodging.md, "The paper's cases"); per channel ``(v, w)`` pairs."""

    xi: float
    k1: tuple[float, float]       # k11i = k21i
    k2: tuple[float, float]       # k12i = k22i
    f: tuple[float, float]
    eta: tuple[float, float]      # eta_i1 = eta_i2
    kappa: tuple[float, float]    # kappa_i = h_i
    K_v: tuple[float, ...]
    K_w: tuple[float, ...]
    chi: float
    Q: float
    lam_up: tuple[float, float]
    lam_lo: tuple[float, float]
    vartheta: tuple[float, float]
    sigma: tuple[float, float]
    g: tuple[float, float]


GAINS = {
    1: DislodgingGains(xi=74 / 101, k1=(34, 28), k2=(3, 2), f=(2, 4), eta=(2.2, 1.3),
                       kappa=(0.2, 0.3), K_v=(0.1, 0.1, 0.1, 0.01), K_w=(0.1, 0.1, 0.1, 0.02),
                       chi=4.0, Q=20.0, lam_up=(4, 2), lam_lo=(1, 1), vartheta=(5, 2.6),
                       sigma=(0.006, 0.001), g=(0.01, 0.001)),
    2: DislodgingGains(xi=68 / 101, k1=(60, 42), k2=(4, 3), f=(1.2, 1.4), eta=(0.6, 1.7),
                       kappa=(0.1, 0.1), K_v=(0.1, 0.1, 0.1, 0.03), K_w=(0.1, 0.1, 0.1, 0.01),
                       chi=3.0, Q=20.0, lam_up=(4, 2), lam_lo=(1, 1), vartheta=(2, 2),
                       sigma=(0.005, 0.001), g=(0.015, 0.01)),
}


def sig(s: np.ndarray, p: float) -> np.ndarray:
    """``sign(s) |s|^p`` (docs/tasks/dislodging.md, "Departures from the paper": real odd root, never NaN for
    s < 0)."""
    return np.sign(s) * np.abs(s) ** p


def transformation(t: np.ndarray, chi: float, Q: float) -> tuple[np.ndarray, np.ndarray]:
    """``l(t)`` and ``l'/l`` (eq. 16, reconstructed), overflow-free form."""
    e = np.exp(-chi * np.asarray(t, dtype=float))
    l = 1.0 / ((1 - 1 / Q) * e + 1 / Q)
    return l, chi * (1 - l / Q)


__all__ = ["GAINS", "DislodgingGains", "sig", "transformation"]
