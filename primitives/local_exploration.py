"""Local exploration of Appendix D (Sec. III-B, eqs. 7-8): the relocation of [5], without HFTS or object model.

When the grasp is far from every Gaussian of the stability model, finger 1 is moved so that
the rest lengths L approach those of the nearest Gaussian's centre, L^c:

* eq. 7: ``J = sum_i (L_i - L_i^c)^2``, ``L_i = |p_i - p_o|``, ``p_o = (p_1 + p_2 + p_3) / 3``
  (the impedance controller's rest lengths: fingertip centres and the virtual frame's origin);
* eq. 8: ``v = dJ/dP_f = sum_i 2 (L_i - L_i^c) dL_i/dP_f``; with ``u_i = (p_i - p_o) / L_i``,
  ``dL_i/dP_f = (delta_if - 1/3) u_i`` (p_o moves by a third of P_f's motion), so
  ``v = 2 sum_i (L_i - L_i^c) (delta_if - 1/3) u_i``;
* the step, in the tangent plane of the contact (the fingertip cannot enter the object):
  ``v* = v - <v, n> n``, ``P_f* = P_f - alpha v*``, alpha = 0.03 (the seed's), at most
  N_max = 5 steps before the nearest Gaussian is recomputed (the caller's loop).

The seed's finger 1 is ``finger=0`` here (index); any finger may be named. ``tips`` are the
fingertip centres in any one frame (``normal`` in the same frame). The step is blind: the new
desired position may lie off the object (Appendix E, Fig. 18); benchmarks/relocation.py
presses each step back onto the object's cloud and counts the steps that left it.

With alpha = 0.03 a step moves the fingertip by 0.03 |v*|, |v| ~ 2 (2/3) |L - L^c|: well under
a millimetre for a 1 cm rest-length error, so N_max = 5 steps change L by a few per cent of the
error. Measured (benchmarks/relocation.py, six test objects, 1000 targets in a 0.02 m ball,
each step pressed back onto the cloud's tangent plane): the mean |L - L^c| goes from 14.9 mm
to 14.4-14.6 mm (15.5 mm on the spray bottle, where it gets worse); no step left the object.
"""
from __future__ import annotations

import math

import numpy as np

#: Step size alpha of the tangent-plane gradient step (Appendix D, Sec. III-B: 0.03).
ALPHA = 0.03
#: Steps before the nearest Gaussian is recomputed (Appendix D: N_max = 5).
N_MAX = 5
N_TIPS = 3


class ExplorationError(ValueError):
    """Inputs the local exploration cannot work with (names the field)."""


def _tips(tips: np.ndarray) -> np.ndarray:
    p = np.asarray(tips, dtype=float)
    if p.shape != (N_TIPS, 3) or not np.isfinite(p).all():
        raise ExplorationError(f"tips must be 3 finite fingertip centres, shape (3, 3); got shape {p.shape}")
    return p


def _target(rest_target: np.ndarray) -> np.ndarray:
    t = np.asarray(rest_target, dtype=float)
    if t.shape != (N_TIPS,) or not np.isfinite(t).all():
        raise ExplorationError(f"rest_target must be 3 finite rest lengths (m); got {rest_target!r}")
    return t


def _finger(finger: int) -> int:
    if finger not in range(N_TIPS):
        raise ExplorationError(f"finger must be 0, 1 or 2 (index, middle, thumb); got {finger!r}")
    return int(finger)


def rest_lengths(tips: np.ndarray) -> np.ndarray:
    """(3,) L_i = |p_i - p_o| of fingertip centres (3, 3)."""
    p = _tips(tips)
    return np.linalg.norm(p - p.mean(axis=0), axis=1)


def rest_length_objective(tips: np.ndarray, rest_target: np.ndarray) -> float:
    """Eq. 7: J = sum_i (L_i - L_i^c)^2."""
    return float(np.sum((rest_lengths(tips) - _target(rest_target)) ** 2))


def rest_length_gradient(tips: np.ndarray, rest_target: np.ndarray, finger: int = 0) -> np.ndarray:
    """Eq. 8: (3,) dJ/dP_f = 2 sum_i (L_i - L_i^c) (delta_if - 1/3) u_i (module doc)."""
    p, t, f = _tips(tips), _target(rest_target), _finger(finger)
    d = p - p.mean(axis=0)
    length = np.linalg.norm(d, axis=1)
    if np.any(length < 1e-12):
        raise ExplorationError("a fingertip sits at the virtual frame's origin: its rest length has no gradient")
    u = d / length[:, None]
    coef = 2.0 * (length - t) * (np.eye(N_TIPS)[f] - 1.0 / N_TIPS)       # dJ/dL_i * (delta_if - 1/3)
    return coef @ u


def exploration_step(tips: np.ndarray, normal: np.ndarray, rest_target: np.ndarray, alpha: float = ALPHA,
                     finger: int = 0) -> np.ndarray:
    """(3,) the next desired position of fingertip ``finger``: P_f - alpha (v - <v, n> n), v of eq. 8,
    n the contact's outward normal (normalised here)."""
    if not (math.isfinite(alpha) and 0.0 < alpha < 1.0):
        raise ExplorationError(f"alpha must be a step size in (0, 1) (the seed's: {ALPHA}); got {alpha}")
    p, f = _tips(tips), _finger(finger)
    n = np.asarray(normal, dtype=float)
    norm = float(np.linalg.norm(n)) if n.shape == (3,) and np.isfinite(n).all() else 0.0
    if norm < 1e-9:
        raise ExplorationError(f"normal must be a finite non-zero 3-vector (the contact's outward normal); got {normal!r}")
    n = n / norm
    v = rest_length_gradient(p, rest_target, f)
    v_t = v - float(v @ n) * n                                           # projected on the tangent plane
    return p[f] - alpha * v_t
