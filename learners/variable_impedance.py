"""Variable impedance for dexterous manipulation, learned from one or more demonstrations
(Appendix C, Section IV-B, eqs. 11-14; Section V-C, Figs. 11-12): the bulb replacement.

**Windows** (``fit_windows``): a recording of the object's pose x (N, d) (the bulb: d = 1,
its rotation angle about its axis, deg) and the manipulating force/torque f (N, d) (N m),
cut into windows of ``window`` = N_t samples every ``step`` samples (``step = window``:
consecutive; smaller: sliding). In each window eq. 13 (eq. 12 without damping, as the seed
does): ``min_{K, x_r} sum_i ||f(i) - K (x_r - x(i))||^2`` subject to eq. 14: ``0 <= K_ij <=
k_lim``, K positive semi-definite, ``||x_r - x(i)|| <= dx_lim`` for every i of the window.

*d = 1, exactly* (``solve_window``): with ``b = K x_r`` the residual ``f_i - b + K x_i`` is
linear in (K, b) and eq. 14 is the polygon ``0 <= K <= k_lim``, ``K lo <= b <= K hi`` with
``[lo, hi] = [max x - dx_lim, min x + dx_lim]`` (empty: the window spans more than 2 dx_lim
and is refused). The problem is a convex QP: scipy's ``lsq_linear`` solves it with b free
(K boxed); if that x_r = b / K lies in [lo, hi] it is the optimum, else the optimum has
x_r = lo or x_r = hi (a convex problem whose relaxed optimum is infeasible has one of the
dropped constraints active), where K is the clipped 1-D least squares, closed form. Exact,
no tolerances, ~0.2 ms a window; SLSQP would reach the same point iteratively. With K = 0
x_r is undetermined and reported as the window's mean x clipped to [lo, hi].
*d > 1* (written, tested on d = 2 only): SLSQP on (the upper triangle of K, x_r), scaled
by k_lim and dx_lim, with the bounds, ``lambda_min(K) >= 0`` and ``dx_lim^2 - ||x_r -
x_i||^2 >= 0`` as constraints (bilinear, not convex: started from the window's centre).

Per window (``ImpedanceWindow``): K, x_r, the RMS residual, the time (the window's centre
and ends), ``x_spread`` (the std of x in the window: K and x_r are identifiable only when
x moves within a window; a still window gives K = f / (x_r - x) for any x_r) and the
completion phi: the seed's ``phi = Phi(x_r)`` (Fig. 11: "the ratio between current
rotational angle and maximal rotational angle"): progress along the line from the start
x(0) to the goal (default: the sample farthest from the start), ``phi = (x_r - x0).(g - x0)
/ |g - x0|^2`` clipped to [0, 1], and the same of the window's mean measured x as the
alternative (the reference leads the measured angle, so ``phi_reference >= phi_measured``
while turning).

**The two-phase model of Fig. 12** (``fit_phase_stiffness`` -> ``PhaseStiffness``): the
windows of one or many demonstrations (Fig. 12b pools 10) give (phi, k); k(phi) = k_flat up
to the break point phi_b, then linear to its upper bound at phi = 1: ``k = k_flat + slope
max(0, phi - phi_b)``, (k_flat, slope) >= 0 by ``lsq_linear`` for each phi_b of a grid
(default 0.30 .. 0.98 by 0.005), the phi_b of least squared error kept. Windows with
``x_spread < min_spread`` are left out. x_r(phi) (Fig. 11) is a GMR (``learners.gmr``) of
a GMM (``learners.gmm.fit_gmm``, BIC, seeded) on the windows' (phi, x_r): smooth, and the
same machinery as the other learned models (a spline would need knots chosen by hand).
``to_json/from_json`` store both (the GMM's priors, means and covariances inline).

Seed values: ``DX_LIM_SEED`` = 60 deg, ``K_LIM_SEED`` = 100 N mm/deg = 0.1 N m/deg; the
learned upper bound 4 N mm/deg; the break point 0.8.

Measured (tests/learners/test_variable_impedance.py: 10 synthetic demonstrations, 60 s at
100 Hz, k = 1.5 N mm/deg (+-10 %) flat to phi = 0.8 then rising to 4 N mm/deg, the bulb
trailing x_r by 28 deg with a 4 Hz grip wobble of 20 deg, windows of 1 s every 0.5 s; 1190
windows solved in 0.5 s): the 1140 excited windows recover k within 9 % (median 1.6 %, 95th
percentile 4.6 %; the rest is mostly x_r's drift of 6.7 deg within a window, which eq. 13
holds constant); the pooled break point 0.805, k_flat 1.48 (truth 1.50), the upper bound
3.93 N mm/deg. phi from the measured angle puts the break at 0.735 (the lag is 0.067 of the
turn). The still windows (no wobble) do not identify k: they end on the dx_lim bound with
k about half the truth.
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, lsq_linear, minimize

from knowexec.knowledge.gmm import GaussianMixtureFile
from knowexec.learners.gmm import FitError, fit_gmm
from knowexec.learners.gmr import GMR

#: Eq. 14's limits in the seed (Section V-C): 60 deg and 100 N mm/deg (in N m/deg).
DX_LIM_SEED = 60.0
K_LIM_SEED = 0.1
#: The seed's two-phase model (Fig. 12b): the break point and the upper bound (N m/deg).
PHI_BREAK_SEED = 0.8
K_UPPER_SEED = 4e-3
#: The break points tried by default.
PHI_GRID = np.round(np.arange(0.30, 0.98 + 1e-9, 0.005), 6)
FORMAT_PHASE = "knowexec.phase_stiffness/1"
PHASES = ("reference", "measured")
LOSSES = ("linear", "soft_l1")


class ImpedanceError(FitError):
    """Recordings, limits or windows eqs. 13-14 cannot use (names the problem and the fix)."""


# ----------------------------------------------------------------------------- one window

def _check_limits(k_lim: float, dx_lim: float) -> None:
    if not (math.isfinite(k_lim) and k_lim > 0):
        raise ImpedanceError(f"k_lim must be a positive number (the seed: 100 N mm/deg = 0.1 N m/deg), got {k_lim}")
    if not (math.isfinite(dx_lim) and dx_lim > 0):
        raise ImpedanceError(f"dx_lim must be a positive number (the seed: 60 deg), got {dx_lim}")


def _objective(k: np.ndarray, x_r: np.ndarray, x: np.ndarray, f: np.ndarray) -> float:
    r = f - (x_r[None, :] - x) @ k.T
    return float(np.sum(r * r))


def _solve_1d(x: np.ndarray, f: np.ndarray, k_lim: float, dx_lim: float) -> tuple[float, float]:
    lo, hi = float(x.max() - dx_lim), float(x.min() + dx_lim)
    # relaxed: f_i = b - K x_i, K in [0, k_lim], b free (eq. 13 with b = K x_r)
    a = np.column_stack([-x, np.ones_like(x)])
    sol = lsq_linear(a, f, bounds=([0.0, -np.inf], [k_lim, np.inf]), method="bvls")
    k, b = float(sol.x[0]), float(sol.x[1])
    if k > 0.0 and lo <= b / k <= hi:
        return k, b / k
    best: tuple[float, float, float] | None = None
    for x_r in (lo, hi):                                  # eq. 14 active: x_r on the boundary
        e = x_r - x
        den = float(e @ e)
        kk = min(max(float(e @ f) / den, 0.0), k_lim) if den > 0 else 0.0
        j = float(np.sum((f - kk * e) ** 2))
        if best is None or j < best[0]:
            best = (j, kk, x_r)
    assert best is not None
    _, k, x_r = best
    if k == 0.0:
        x_r = min(max(float(x.mean()), lo), hi)          # undetermined: the window's centre
    return k, x_r


def _solve_nd(x: np.ndarray, f: np.ndarray, k_lim: float, dx_lim: float) -> tuple[np.ndarray, np.ndarray]:
    n, d = x.shape
    iu = np.triu_indices(d)
    centre = 0.5 * (x.min(axis=0) + x.max(axis=0))
    scale_f = max(float(np.sum(f * f)), 1e-300)

    def unpack(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.zeros((d, d))
        k[iu] = th[:len(iu[0])] * k_lim
        k = k + np.triu(k, 1).T
        return k, centre + th[len(iu[0]):] * dx_lim

    def fun(th: np.ndarray) -> tuple[float, np.ndarray]:
        k, x_r = unpack(th)
        e = x_r[None, :] - x
        r = f - e @ k.T
        g_k = -2.0 * r.T @ e
        g_th_k = np.where(iu[0] == iu[1], g_k[iu], g_k[iu] + g_k.T[iu]) * k_lim
        g_xr = -2.0 * (k.T @ r.sum(axis=0)) * dx_lim
        return float(np.sum(r * r)) / scale_f, np.concatenate([g_th_k, g_xr]) / scale_f

    def ball(th: np.ndarray) -> np.ndarray:                     # eq. 14, scaled: 1 - |x_r - x_i|^2 / dx^2
        _, x_r = unpack(th)
        return 1.0 - np.sum((x_r[None, :] - x) ** 2, axis=1) / dx_lim ** 2

    def ball_jac(th: np.ndarray) -> np.ndarray:
        _, x_r = unpack(th)
        jac = np.zeros((n, th.size))
        jac[:, len(iu[0]):] = -2.0 * (x_r[None, :] - x) / dx_lim
        return jac

    def psd(th: np.ndarray) -> float:
        k, _ = unpack(th)
        return float(np.linalg.eigvalsh(k)[0]) / k_lim

    e0 = centre[None, :] - x
    k0 = np.linalg.lstsq(e0, f, rcond=None)[0].T if np.linalg.matrix_rank(e0) == d else np.zeros((d, d))
    w, v = np.linalg.eigh(0.5 * (k0 + k0.T))
    k0 = np.clip((v * np.clip(w, 0, None)) @ v.T, 0.0, k_lim)
    th0 = np.concatenate([k0[iu] / k_lim, np.zeros(d)])
    bounds = [(0.0, 1.0)] * len(iu[0]) + [(-1.0, 1.0)] * d
    res = minimize(fun, th0, jac=True, method="SLSQP", bounds=bounds,
                   constraints=[{"type": "ineq", "fun": ball, "jac": ball_jac}, {"type": "ineq", "fun": psd}],
                   options={"maxiter": 300, "ftol": 1e-12})
    k, x_r = unpack(res.x)
    if float(np.min(ball(res.x))) < -1e-6 or psd(res.x) < -1e-6:
        raise ImpedanceError(f"no x_r within dx_lim = {dx_lim:g} of every sample of a window (SLSQP: "
                             f"{res.message}); shorten the window or raise dx_lim")
    return k, x_r


def solve_window(x: np.ndarray, f: np.ndarray, *, k_lim: float = K_LIM_SEED,
                 dx_lim: float = DX_LIM_SEED) -> tuple[np.ndarray, np.ndarray, float]:
    """Eqs. 13-14 on one window: (K (d, d), x_r (d,), RMS residual) for x, f (n, d) or (n,)."""
    _check_limits(k_lim, dx_lim)
    xx, ff = _as_series(x, "x"), _as_series(f, "f")
    if xx.shape != ff.shape:
        raise ImpedanceError(f"x and f must have the same shape (n, d), got {xx.shape} and {ff.shape}")
    n, d = xx.shape
    if n < d + 2:
        raise ImpedanceError(f"a window of {n} samples cannot fit K and x_r in {d} dimension(s); "
                             f"give at least {d + 2}")
    span = float(np.max(np.ptp(xx, axis=0)))
    if span > 2.0 * dx_lim:
        raise ImpedanceError(f"the window's x spans {span:.4g} > 2 dx_lim = {2 * dx_lim:.4g}: no x_r is within "
                             "dx_lim of every sample (eq. 14); shorten the window or raise dx_lim")
    if d == 1:
        k1, xr1 = _solve_1d(xx[:, 0], ff[:, 0], k_lim, dx_lim)
        k, x_r = np.array([[k1]]), np.array([xr1])
    else:
        k, x_r = _solve_nd(xx, ff, k_lim, dx_lim)
    return k, x_r, math.sqrt(_objective(k, x_r, xx, ff) / n)


def _as_series(a: object, what: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] < 1:
        raise ImpedanceError(f"{what} must be (N,) or (N, d), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argmax(~np.all(np.isfinite(arr), axis=1)))
        raise ImpedanceError(f"{what} row {bad} is not finite; drop or interpolate the tracker's dropouts first")
    return arr


# ----------------------------------------------------------------------------- windows

@dataclass(frozen=True, eq=False)
class ImpedanceWindow:
    """One window's eq. 13-14 solution: ``K`` (d, d), ``x_r`` (d,), ``rms_residual`` (f's
    units), the time ``t`` (the window's centre) and its ends, ``x_spread`` (std of x in the
    window, summed over dimensions in quadrature), the completion from x_r
    (``phi_reference``, the seed's) and from the window's mean measured x (``phi_measured``)."""

    t: float
    t_start: float
    t_end: float
    K: np.ndarray
    x_r: np.ndarray
    rms_residual: float
    x_spread: float
    phi_reference: float
    phi_measured: float
    n_samples: int

    @property
    def k(self) -> float:
        """K for d = 1 (the bulb's torsional stiffness)."""
        if self.K.shape != (1, 1):
            raise ImpedanceError(f"k is the 1-D stiffness; this window's K is {self.K.shape}: use K")
        return float(self.K[0, 0])

    def phi(self, phase: str) -> float:
        if phase not in PHASES:
            raise ImpedanceError(f"phase must be 'reference' (the seed's phi = Phi(x_r)) or 'measured', got {phase!r}")
        return self.phi_reference if phase == "reference" else self.phi_measured


def completion(x: np.ndarray, x_start: np.ndarray, x_goal: np.ndarray) -> np.ndarray:
    """phi in [0, 1]: progress of x (M, d) along the line from x_start to x_goal."""
    line = np.asarray(x_goal, dtype=float) - np.asarray(x_start, dtype=float)
    den = float(line @ line)
    if den <= 0.0:
        raise ImpedanceError("x_goal equals x_start: the demonstration does not move; phi is undefined")
    return np.clip((np.atleast_2d(x) - x_start) @ line / den, 0.0, 1.0)


def fit_windows(t: object, x: object, f: object, *, window: int, step: int | None = None,
                k_lim: float = K_LIM_SEED, dx_lim: float = DX_LIM_SEED,
                x_start: object = None, x_goal: object = None) -> tuple[ImpedanceWindow, ...]:
    """Eqs. 13-14 in every window of ``window`` samples, one every ``step`` (default
    ``window``: consecutive) over the recording t (N,) s, x (N, d), f (N, d) (module doc).
    phi runs from ``x_start`` (default x[0]) to ``x_goal`` (default the sample farthest from it)."""
    _check_limits(k_lim, dx_lim)
    tt = np.asarray(t, dtype=float).reshape(-1)
    xx, ff = _as_series(x, "x"), _as_series(f, "f")
    n, d = xx.shape
    if tt.shape[0] != n or ff.shape != xx.shape:
        raise ImpedanceError(f"t, x and f must have one row per sample: got {tt.shape[0]}, {xx.shape}, {ff.shape}")
    if not np.all(np.isfinite(tt)) or np.any(np.diff(tt) <= 0):
        raise ImpedanceError("t must be finite and increasing")
    if not isinstance(window, (int, np.integer)) or window < d + 2 or window > n:
        raise ImpedanceError(f"window must be a whole number of samples in [{d + 2}, {n}] (N_t of eq. 11), got {window!r}")
    step = int(window) if step is None else step
    if not isinstance(step, (int, np.integer)) or step < 1:
        raise ImpedanceError(f"step must be a whole number of samples >= 1 (= window: consecutive windows), got {step!r}")
    x0 = xx[0] if x_start is None else np.asarray(x_start, dtype=float).reshape(d)
    if x_goal is None:
        goal = xx[int(np.argmax(np.sum((xx - x0) ** 2, axis=1)))]
    else:
        goal = np.asarray(x_goal, dtype=float).reshape(d)
    out = []
    for s in range(0, n - int(window) + 1, int(step)):
        sl = slice(s, s + int(window))
        xw, fw = xx[sl], ff[sl]
        try:
            k, x_r, rms = solve_window(xw, fw, k_lim=k_lim, dx_lim=dx_lim)
        except ImpedanceError as exc:
            raise ImpedanceError(f"window at t = {tt[s]:.3f}..{tt[sl][-1]:.3f} s: {exc}") from None
        phis = completion(np.vstack([x_r, xw.mean(axis=0)]), x0, goal)
        out.append(ImpedanceWindow(float(0.5 * (tt[s] + tt[sl][-1])), float(tt[s]), float(tt[sl][-1]), k, x_r,
                                   rms, float(np.sqrt(np.sum(np.var(xw, axis=0)))), float(phis[0]),
                                   float(phis[1]), int(window)))
    return tuple(out)


# ----------------------------------------------------------------------------- Fig. 12

@dataclass(frozen=True, eq=False)
class PhaseStiffness:
    """Fig. 12's two-phase stiffness ``k(phi) = k_flat + slope max(0, phi - phi_break)``
    (N m/deg; ``k_upper`` its value at phi = 1) and Fig. 11's reference x_r(phi), a GMR of
    ``xr_gmm`` over (phi, x_r); ``phase`` which phi ("reference" or "measured"); ``rms`` of
    the stiffness fit over ``n_windows`` windows of ``n_demos`` demonstrations."""

    phi_break: float
    k_flat: float
    slope: float
    k_upper: float
    phase: str
    rms: float
    n_windows: int
    n_demos: int
    xr_gmm: GaussianMixtureFile

    def stiffness(self, phi: object) -> np.ndarray:
        """k at completion(s) phi (clipped to [0, 1])."""
        p = np.clip(np.asarray(phi, dtype=float), 0.0, 1.0)
        return self.k_flat + self.slope * np.maximum(0.0, p - self.phi_break)

    def reference(self, phi: object) -> np.ndarray:
        """(M, d) x_r at completion(s) phi (GMR, E[x_r | phi])."""
        p = np.clip(np.asarray(phi, dtype=float).reshape(-1, 1), 0.0, 1.0)
        g = GMR(self.xr_gmm, [0], list(range(1, self.xr_gmm.dim)))
        return g.predict(p)

    def to_json(self) -> str:
        g = self.xr_gmm
        return json.dumps({"format": FORMAT_PHASE, "units": {"k": "N m/deg", "phi": "1", "x_r": "deg"},
                           "phi_break": self.phi_break, "k_flat": self.k_flat, "slope": self.slope,
                           "k_upper": self.k_upper, "phase": self.phase, "rms": self.rms,
                           "n_windows": self.n_windows, "n_demos": self.n_demos,
                           "xr_gmm": {"dims": ["phi"] + [f"x_r{i}" for i in range(g.dim - 1)],
                                      "priors": g.priors.tolist(), "means": g.means.tolist(),
                                      "covariances": g.covariances.tolist()}}, indent=1)

    @classmethod
    def from_json(cls, text: str) -> PhaseStiffness:
        try:
            d = json.loads(text)
            if d.get("format") != FORMAT_PHASE:
                raise ImpedanceError(f"phase stiffness JSON: format {d.get('format')!r}, expected "
                                     f"{FORMAT_PHASE!r}; write it with PhaseStiffness.to_json")
            g = d["xr_gmm"]
            gmm = GaussianMixtureFile(np.asarray(g["priors"], dtype=float), np.asarray(g["means"], dtype=float),
                                      np.asarray(g["covariances"], dtype=float))
            return cls(float(d["phi_break"]), float(d["k_flat"]), float(d["slope"]), float(d["k_upper"]),
                       str(d["phase"]), float(d["rms"]), int(d["n_windows"]), int(d["n_demos"]), gmm)
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as exc:
            raise ImpedanceError(f"phase stiffness JSON cannot be read ({type(exc).__name__}: {exc}); "
                                 "write it with PhaseStiffness.to_json") from None


def hinge_fit(phi: np.ndarray, k: np.ndarray, grid: np.ndarray = PHI_GRID,
              min_after: int = 3, loss: str = "linear") -> tuple[float, float, float, float]:
    """(phi_b, k_flat, slope, cost) of ``k = k_flat + slope max(0, phi - phi_b)``, both >= 0,
    fitted for each phi_b of ``grid`` with at least ``min_after`` points beyond it. ``loss``
    "linear": least squares (``lsq_linear``, cost the squared error); "soft_l1": scipy's robust
    loss at the scale of k's median absolute deviation (windows a step of the reference cut
    through give k far off: they weigh as their distance, not its square), cost its sum."""
    if loss not in LOSSES:
        raise ImpedanceError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    scale = max(1.4826 * float(np.median(np.abs(k - np.median(k)))), 1e-12)
    best: tuple[float, float, float, float] | None = None
    for pb in np.asarray(grid, dtype=float):
        hinge = np.maximum(0.0, phi - pb)
        if np.count_nonzero(hinge > 0) < min_after or np.count_nonzero(hinge == 0) < min_after:
            continue
        a = np.column_stack([np.ones_like(phi), hinge])
        sol = lsq_linear(a, k, bounds=([0.0, 0.0], [np.inf, np.inf]), method="bvls")
        x, cost = sol.x, float(np.sum((k - a @ sol.x) ** 2))
        if loss == "soft_l1":
            fit = least_squares(lambda v: a @ v - k, np.maximum(x, 0.0), bounds=([0.0, 0.0], [np.inf, np.inf]),
                                loss="soft_l1", f_scale=scale)
            x, cost = fit.x, float(fit.cost)
        if best is None or cost < best[3] - 1e-15 * max(cost, 1e-300):
            best = (float(pb), float(x[0]), float(x[1]), cost)
    if best is None:
        raise ImpedanceError(f"no break point in the grid [{grid[0]:g}, {grid[-1]:g}] has {min_after} windows on "
                             "each side; record the whole task or give a wider grid")
    return best


def fit_phase_stiffness(demos: Sequence[Sequence[ImpedanceWindow]], *, phase: str = "reference",
                        grid: Sequence[float] | np.ndarray = PHI_GRID, min_spread: float = 0.0,
                        xr_components: int = 5, seed: int = 0, loss: str = "linear") -> PhaseStiffness:
    """Fig. 12's model pooled over the windows of ``demos`` (one sequence of windows per
    demonstration, from ``fit_windows``; d = 1). ``min_spread`` (x's units) leaves out
    windows too still to identify K; ``loss``: the hinge fit's (``hinge_fit``)."""
    if phase not in PHASES:
        raise ImpedanceError(f"phase must be 'reference' (the seed's phi = Phi(x_r)) or 'measured', got {phase!r}")
    if not min_spread >= 0:
        raise ImpedanceError(f"min_spread must be >= 0, got {min_spread}")
    if len(demos) and isinstance(demos[0], ImpedanceWindow):
        raise ImpedanceError("demos must be one sequence of windows per demonstration: wrap a single "
                             "demonstration's windows as [windows]")
    if len(demos) == 0 or any(len(w) == 0 for w in demos):
        raise ImpedanceError("every demonstration needs at least one window: run fit_windows on each")
    rows = [w for demo in demos for w in demo if w.x_spread >= min_spread]
    if any(w.K.shape != (1, 1) for w in rows):
        raise ImpedanceError("the two-phase model is for a 1-D x (the bulb's angle); these windows have "
                             f"K of shape {rows[0].K.shape}")
    if len(rows) < 8:
        raise ImpedanceError(f"only {len(rows)} windows with x_spread >= {min_spread:g}; record more or "
                             "lower min_spread")
    phi = np.array([w.phi(phase) for w in rows])
    k = np.array([w.k for w in rows])
    pb, k_flat, slope, _ = hinge_fit(phi, k, np.asarray(grid, dtype=float), loss=loss)
    sse = float(np.sum((k - k_flat - slope * np.maximum(0.0, phi - pb)) ** 2))
    data = np.column_stack([phi, np.array([w.x_r for w in rows])])
    c, s = data.mean(axis=0), np.maximum(data.std(axis=0), 1e-12)
    gz = fit_gmm((data - c) / s, max_components=xr_components, seed=seed)   # standardised: reg_covar relative
    gmm = GaussianMixtureFile(gz.priors, gz.means * s + c, gz.covariances * np.outer(s, s))
    return PhaseStiffness(pb, k_flat, slope, k_flat + slope * (1.0 - pb), phase, math.sqrt(sse / len(rows)),
                          len(rows), len(demos), gmm)
