"""A BioTac-like tactile sensor: 19 impedance electrodes per fingertip (issue 11, item 2).

Appendix D of the seed reads "the 19 dimensional pressure data from the electrode
impedances, which are related to the contact features such as contact force, contact
location and deformation", at 100 Hz, on each of three fingertips (57 channels, PCA to 8).
This module is that reading as a deterministic function of (contact force, contact point
in the fingertip frame) plus seeded Gaussian noise. Pure numpy, vectorised over fingertips.

**The fingertip frame** is the Allegro's (``world.allegro``): origin at the fingertip
sphere's centre (r = 14 mm), +z along the finger out of the tip, +x the pad (the side the
fingertip moves to when the distal joint flexes: the side that meets an object).

**Electrode layout** (:data:`BIOTAC_ELECTRODES_MM`, :func:`electrode_directions`): the 19
surface points of the BioTac's electrodes in SynTouch's sensor frame (mm; x along the
finger to the tip, y lateral, z the pad's normal, pad at -z), the values published with
the SynTouch product manual and used by open BioTac drivers. The BioTac core is a
capsule, our fingertip a sphere, so the layout is carried over by its surface geometry:
each electrode keeps its azimuth about the finger's axis (``phi = atan2(y, -z)``, 0 at the
pad's centre line) and its distance from the tip along the finger ``s = 8 mm - x`` (8 mm:
the core's distal end, just past electrode 7) becomes the polar angle from the tip axis
``theta = s / 14 mm`` (arc length on the sphere). The electrodes then cover the pad and
the tip, theta 7-88 deg from the tip axis on the pad hemisphere (x > 0), none on the
nail side, as on the BioTac: electrodes 1-6 and 11-16 the two lateral rows, 7-10 around
the tip, 17-19 the pad's centre line.

**Model** (:class:`BioTacParams`; its numbers are stated there):

1. The contact point ``p`` (fingertip frame) gives the outward normal ``n = p / |p|``;
   the force on the fingertip ``f`` splits into the normal load ``F_n = max(0, -f.n)``
   (pressing in) and the shear ``f_t = f - (f.n) n``.
2. Skin indentation, Hertz's sphere on an elastic half space:
   ``delta = (9 F_n^2 / (16 E*^2 R))^(1/3)``, contact radius ``a = sqrt(R delta)``.
3. The skin is dragged by shear: the centre of the deformation moves along the surface
   by ``c_shear * |f_t|`` in the shear's direction (``q = normalise(n + c_shear f_t / R)``).
4. The indentation spreads over the core under the skin: electrode i's local skin
   deflection is ``u_i = delta * exp(-d_i^2 / (2 w^2))``, ``d_i`` the chord distance
   between the electrode and the deformation centre on the sphere, width
   ``w = w0 + a`` (a wider contact spreads wider).
5. The fluid layer between skin and electrode thins by ``u_i``; its impedance change,
   saturating when the layer (thickness ``h``) is squeezed out:
   ``dE_i = g h tanh(u_i / h)`` counts (``g`` counts/mm at small deflections).
6. Reading = baseline + dE + N(0, noise_std^2), clipped to the 12-bit range [0, 4095]
   (rounded to counts when ``quantise``).

The readings rise with the electrode's impedance (the skin pressed onto it); every term
is smooth and monotone in ``F_n`` at a fixed contact point and shear.
:class:`TactileSampler` holds a reading and refreshes it every ``period`` s of simulated
time (100 Hz), the BioTac's rate in the seed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Number of impedance electrodes of a BioTac.
N_ELECTRODES = 19
#: 12-bit counts.
FULL_SCALE = 4095.0

#: The BioTac's 19 electrodes on its core surface, SynTouch's sensor frame (mm): x along the
#: finger (tip +), y lateral, z the pad normal (pad at -z). Rows are electrodes 1..19.
BIOTAC_ELECTRODES_MM = np.array([
    [1.368, -6.690, -1.538], [-2.700, -4.840, -5.057], [-6.200, -4.840, -5.057],
    [-8.000, -6.829, -1.538], [-10.500, -4.840, -5.057], [-13.400, -6.829, -1.538],
    [6.288, 0.000, -3.076], [4.324, -2.782, -4.750], [4.324, 2.782, -4.750],
    [2.011, 0.000, -6.705], [1.368, 6.690, -1.538], [-2.700, 4.840, -5.057],
    [-6.200, 4.840, -5.057], [-8.000, 6.829, -1.538], [-10.500, 4.840, -5.057],
    [-13.400, 6.829, -1.538], [-2.800, 0.000, -7.000], [-9.800, 0.000, -7.000],
    [-13.600, 0.000, -7.000],
])
#: The BioTac core's distal end along its x axis (mm): where the arc length to an electrode starts.
BIOTAC_TIP_X_MM = 8.0


class TactileError(ValueError):
    """Tactile model inputs or parameters a caller got wrong (names the argument and the fix)."""


def electrode_directions(radius: float = 0.014) -> np.ndarray:
    """(19, 3) unit vectors from the fingertip sphere's centre to the electrodes, fingertip frame.

    The BioTac layout carried onto the sphere by azimuth about the finger axis and arc
    length from the tip (module doc)."""
    if not radius > 0.0:
        raise TactileError(f"fingertip radius must be > 0 m, got {radius}")
    e = BIOTAC_ELECTRODES_MM
    s = (BIOTAC_TIP_X_MM - e[:, 0]) * 1e-3                 # arc length from the tip (m)
    theta = s / radius                                      # polar angle from the tip axis (+z)
    phi = np.arctan2(e[:, 1], -e[:, 2])                     # azimuth, 0 on the pad's centre line (+x)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)


@dataclass(frozen=True)
class BioTacParams:
    """The sensor model's constants (SI unless stated; module doc for the equations).

    * ``radius`` 14 mm, the fingertip sphere (SynTouch's size).
    * ``e_star`` 1 MPa, Hertz's effective modulus of skin over fluid: 0.34 mm indentation
      at 1 N, 1.6 mm at 10 N, 2.5 mm at 20 N (the BioTac's skin gives a few mm under
      grasping loads; its fluid layer is about 2 mm).
    * ``width`` 3 mm, the spread of an indentation over the core (w0), about the
      electrodes' spacing; the contact radius ``a`` adds to it.
    * ``shear_compliance`` 0.3 mm/N, how far shear drags the skin's deformation.
    * ``gain`` 400 counts/mm of skin deflection over an electrode, ``fluid`` 2 mm the fluid
      layer (the response saturates towards ``gain * fluid`` = 800 counts).
    * ``baseline`` 3000 counts (one for all or 19 values), ``noise_std`` 2 counts.
    * ``period`` 0.01 s (100 Hz); ``quantise``: round to whole counts.
    """

    radius: float = 0.014
    e_star: float = 1.0e6
    width: float = 0.003
    shear_compliance: float = 3.0e-4
    gain: float = 400.0
    fluid: float = 0.002
    baseline: float | tuple[float, ...] = 3000.0
    noise_std: float = 2.0
    period: float = 0.01
    quantise: bool = False

    def __post_init__(self) -> None:
        for name in ("radius", "e_star", "width", "gain", "fluid", "period"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0.0):
                raise TactileError(f"BioTacParams.{name} must be a finite number > 0, got {v}")
        for name in ("shear_compliance", "noise_std"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise TactileError(f"BioTacParams.{name} must be a finite number >= 0, got {v}")
        b = np.asarray(self.baseline, dtype=float)
        if b.shape not in ((), (N_ELECTRODES,)) or not np.all((b >= 0.0) & (b <= FULL_SCALE)):
            raise TactileError(f"BioTacParams.baseline must be one value or {N_ELECTRODES} values in "
                               f"[0, {FULL_SCALE:.0f}] counts, got {self.baseline}")


class BioTacModel:
    """The 19-electrode reading of any number of fingertips (module doc)."""

    def __init__(self, params: BioTacParams = BioTacParams()) -> None:
        self.params = params
        self.electrodes = electrode_directions(params.radius)              # (19, 3) unit
        self.baseline = np.broadcast_to(np.asarray(params.baseline, dtype=float), (N_ELECTRODES,)).copy()
        p = params
        self._electrodes_t = np.ascontiguousarray(self.electrodes.T)      # (3, 19)
        self._hertz = 9.0 / (16.0 * p.e_star ** 2 * p.radius)              # delta^3 = hertz * F^2

    def indentation(self, normal_force: np.ndarray) -> np.ndarray:
        """Hertz's indentation depth (m) of the skin under a normal load (N, >= 0)."""
        return np.cbrt(self._hertz * np.square(np.maximum(normal_force, 0.0)))   # Hertz: delta = (9F^2/16E*^2R)^(1/3)

    def change(self, force: np.ndarray, point: np.ndarray) -> np.ndarray:
        """The noise-free change from the baseline (counts): (..., 3) force on the fingertip
        and (..., 3) contact point, both in the fingertip frame -> (..., 19). A zero force
        (no contact) gives zeros wherever the point is."""
        p = self.params
        f = np.asarray(force, dtype=float)
        x = np.asarray(point, dtype=float)
        if f.shape[-1:] != (3,) or x.shape[-1:] != (3,):
            raise TactileError(f"force and point must have shape (..., 3) (fingertip frame), got {f.shape} and {x.shape}")
        n = x / np.maximum(np.sqrt((x * x).sum(axis=-1, keepdims=True)), 1e-12)   # outward normal
        fn = (f * n).sum(axis=-1, keepdims=True)
        load = np.maximum(-fn, 0.0)                                        # pressing in
        centre = n + (p.shear_compliance / p.radius) * (f - fn * n)        # the skin dragged by the shear
        centre /= np.sqrt((centre * centre).sum(axis=-1, keepdims=True))
        delta = self.indentation(load)                                     # (..., 1)
        w = p.width + np.sqrt(p.radius * delta)                            # w0 + contact radius a
        d2 = (2.0 * p.radius ** 2) * (1.0 - centre @ self._electrodes_t)   # chord distance^2 (m^2), unit vectors
        u = delta * np.exp(-d2 / (2.0 * w * w))                            # local skin deflection (m)
        return p.gain * 1e3 * p.fluid * np.tanh(u / p.fluid)               # counts (gain per mm)

    def read(self, force: np.ndarray, point: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Readings (counts): baseline + change + noise from ``rng`` (none without it),
        clipped to 12 bits. Shapes as ``change``."""
        out = self.change(force, point)
        out += self.baseline
        if rng is not None and self.params.noise_std > 0.0:
            out += self.params.noise_std * rng.standard_normal(out.shape)
        if self.params.quantise:
            np.rint(out, out=out)
        np.maximum(out, 0.0, out=out)                  # 12 bits (np.clip costs twice as much here)
        return np.minimum(out, FULL_SCALE, out=out)

    def contact_direction(self, reading: np.ndarray, threshold: float = 10.0) -> np.ndarray | None:
        """The contact's outward normal (fingertip frame) as the tactile array sees it: the
        electrode directions weighted by their rise over the baseline beyond ``threshold``
        counts, normalised; None when no electrode rises that far (no contact felt)."""
        rise = np.asarray(reading, dtype=float) - self.baseline - threshold
        if rise.shape != (N_ELECTRODES,):
            raise TactileError(f"reading must have {N_ELECTRODES} channels, got shape {rise.shape}")
        weight = np.maximum(rise, 0.0)
        if not weight.any():
            return None
        v = weight @ self.electrodes
        return v / np.linalg.norm(v)


class TactileSampler:
    """The sensor's sampling: a reading per fingertip refreshed every ``period`` s of
    simulated time and held in between, its noise from one seeded generator."""

    def __init__(self, n_fingertips: int, params: BioTacParams = BioTacParams(), seed: int = 0) -> None:
        if n_fingertips < 1:
            raise TactileError(f"n_fingertips must be >= 1, got {n_fingertips}")
        self.model = BioTacModel(params)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7AC7]))   # apart from the world's other seeded draws
        self._n = int(n_fingertips)
        self._next = float(params.period)          # the constructor's reading is the t = 0 sample
        self._count = 0
        self.reading = self.model.read(np.zeros((self._n, 3)), np.tile([1.0, 0.0, 0.0], (self._n, 1)), self._rng)
        self.sampled_at = 0.0

    def due(self, t: float) -> bool:
        """Whether a new sample is due at simulated time ``t`` (s)."""
        return t >= self._next - 1e-9

    def update(self, t: float, force: np.ndarray, point: np.ndarray) -> bool:
        """At time ``t``, take a new sample from (n, 3) forces and points (fingertip frames)
        if one is due; returns whether it did. Between samples the reading is held."""
        if not self.due(t):
            return False
        self.reading = self.model.read(force, point, self._rng)
        self.sampled_at = float(t)
        self._count = int(np.floor(t / self.model.params.period + 1e-6)) + 1
        self._next = self._count * self.model.params.period
        return True
