"""A plastic, volume-conserving pizza dough on a height field, rolled by a rolling pin.

The seed's Chapter 2 (Figures 2.1, 2.3): a KUKA LWR holding a rolling pin rolls a dough
ball into a flat disc of a target area; each roll goes along the dough's 2nd principal
direction. DART has no plastic material, so the dough lives here in numpy (DESIGN.md,
"World"): each step the pin's pose goes in, :meth:`HeightFieldDough.press` flows the dough
and returns the force and torque to apply to the pin's DART body.

Model (each in one place, in :meth:`HeightFieldDough.press` and ``_flow``):

* **State.** ``h[j, i] >= 0``, the height of the dough's top above the table on a square
  grid of cell centres ``(x[i], y[j])``; volume ``V = sum(h) cell^2``. The initial shape is
  a seeded, slightly irregular half-ellipsoid dome (:func:`initial_dome`).
* **Pin.** A cylinder of radius ``R``; its lower surface over the grid is
  ``z_pin = c_z + m s - sqrt(R^2 - d^2)`` for cells with axial coordinate ``|s| <= L/2``
  and horizontal distance ``|d| < R`` to the axis line (``m`` the axis slope: a small
  tilt is handled by projecting the axis on the table). Penetration
  ``delta = table_z + h - z_pin`` where positive.
* **Contact.** Penalty pressure ``p = k delta`` (``contact_stiffness``).
* **Flow (Bingham plastic in series with the penalty spring).** Where ``p > p_y`` the dough
  thins at ``dh/dt = -(p - p_y) / eta`` (``viscosity`` ``eta``, Pa s/m), by no more than
  brings ``p`` back to ``p_y`` and never below ``min_thickness``; under a pin pushed down at
  a steady rate the pressure settles at ``p = p_y + eta |dh/dt|``.
* **Redistribution (exact).** The volume removed from the flowing cells is deposited
  ``deposit_gap_cells`` cells beyond the edges of the flowing region: a share
  ``1 - lateral_fraction`` along the rolling direction ``u`` (horizontal, perpendicular to
  the axis), per axial strip of one cell, ahead of and behind the patch (``forward_share``
  ahead of a moving pin, 1/2 at rest); the rest sideways along the axis, per strip along
  ``u``, beyond the patch's lateral edges (the dough's sides, or the pin's ends). Each
  deposit is spread bilinearly on the four cell centres around its point, with weights
  summing to one, so the volume is conserved to rounding (~1e-16 relative a step).
* **Force on the pin.** ``f = sum_i p_i A (z - d_i / sqrt(R^2 - d_i^2) u)``: the pressure
  acts along the cylinder's normal (``sqrt(R^2 - d^2)`` floored at 0.3 R, so the horizontal
  part is at most ~3 times the vertical), so the front of the contact pushes the pin
  back; plus a rolling resistance
  ``-mu F_n v / |v|`` on the horizontal motion (``rolling_friction``), and the bare table's
  penalty ``table_stiffness * depth`` on the pin's lowest line. Torque about the pin
  centre: ``a x sum_i s_i f_i`` (a normal force passes through the axis, so only its
  axial lever ``s_i`` counts; the rolling resistance acts through the axle of a free
  roller, at the pressure centre): an off-centre contact twists the wrist like the real
  F/T sensor sees it.

Speed: a call reads only the cells under the pin (a cached stencil of its footprint per
axis direction, on a zero-padded copy of the grid so the stencil never leaves the array)
and writes only the cells in contact and the deposit points. A pin above the dough returns
after one comparison with a bound of the heights (the rows a deposit raised lose their
bound until the pin leaves the dough; then all bounds are recomputed).

Limits: the yield pressure does not grow as the sheet thins (no friction hill), so under a
constant force the wide middle of the dough thins least and stays domed; only the pin's
lower half touches (dough above its axis is ignored); no elastic recovery or slumping
under gravity; rolls along a diagonal leave a ~1 mm corrugation with the cell's period;
the grid's edge is a wall (deposits are kept on the grid, so dough pushed there piles up):
keep the dough well inside ``extent``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

AREA_MIN_HEIGHT = 5e-4      # m: thinner smears are not dough (area, footprint, camera)
_MIN_COS = 0.3              # sqrt(R^2 - d^2) >= 0.3 R in the pressure's direction: |slope| <~ 3
_SPEED_EPS = 1e-3           # m/s: the rolling resistance is smoothed below this speed
_TABLE_SAMPLES = 5          # points along the pin's lowest line for the table penalty
_STENCIL_STEP = math.radians(0.25)   # axis directions sharing a footprint stencil
_PAD = 0.25                 # m of zero padding around the grid: pins with L/2 + R < ~0.24 m


def ball_volume(radius: float) -> float:
    """Volume of a sphere, ``4/3 pi r^3`` (m^3)."""
    return 4.0 / 3.0 * math.pi * radius ** 3


@dataclass(frozen=True)
class DoughParams:
    """Material, contact and grid parameters of the dough (SI units).

    Defaults (chosen, not measured: the seed publishes no rheology): a ball of radius
    45 mm (3.8e-4 m^3, ~400 g of dough) sagged into a dome of 55 mm footprint radius and
    ~60 mm height (~0.0095 m^2 seen from above, inside the seed's first phase of
    < 0.012 m^2); rolled out to 0.045 m^2 it would be ~8.5 mm thick. ``yield_pressure``
    2 kPa: a 20-40 N push on the 50-150 cm^2 a pin covers on such a dough flows, a touch of
    a few newtons (or a penetration under ``p_y / k`` = 2 mm) does not. ``viscosity``
    (Pa s/m, the excess pressure per thinning speed) is set so that a pin held at 30-40 N
    and rolled at 0.1 m/s along the 2nd principal direction takes the dough from ~0.01 to
    ~0.03-0.04 m^2 in 3 rolls and past 0.045 m^2 in 4-6 (the seed: 0.012 -> 0.045 m^2 over a
    demonstration of a few rolls). ``contact_stiffness`` 1 MPa/m: 2 mm of elastic
    penetration at yield. ``rolling_friction`` 0.1 and ``table_stiffness`` 1e5 N/m are
    plausible values; ``cell`` 2.5 mm on a 0.40 m grid gives 160 x 160 cells.
    """

    volume: float = ball_volume(0.045)      # m^3
    initial_radius: float = 0.055            # m, footprint radius of the initial dome
    yield_pressure: float = 2.0e3            # Pa
    viscosity: float = 1.0e5                 # Pa s / m: dh/dt = -(p - p_y) / viscosity
    contact_stiffness: float = 1.0e6         # Pa / m: p = k * penetration
    min_thickness: float = 0.002             # m
    lateral_fraction: float = 0.15           # share of displaced volume going sideways
    cell: float = 0.0025                     # m, grid cell size
    extent: float = 0.40                     # m, side of the square grid
    rolling_friction: float = 0.1            # horizontal resistance / normal force
    table_stiffness: float = 1.0e5           # N / m, the bare table under the pin
    deposit_gap_cells: float = 1.6           # cells beyond the flowing edge the dough lands
    forward_share: float = 0.7               # share deposited ahead of a moving pin
    share_speed: float = 0.01                # m/s, speed at which the forward bias sets in
    irregularity: float = 0.03               # relative seeded radius perturbation

    def __post_init__(self) -> None:
        positive = ("volume", "initial_radius", "viscosity", "contact_stiffness", "cell",
                    "extent", "table_stiffness", "share_speed")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"DoughParams.{name} must be a positive finite number, "
                                 f"got {value!r}")
        for name in ("yield_pressure", "min_thickness", "rolling_friction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"DoughParams.{name} must be >= 0 and finite, got {value!r}")
        for name in ("lateral_fraction", "forward_share"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"DoughParams.{name} must be in [0, 1], got {value!r}")
        if not 0.0 <= self.irregularity < 0.3:
            raise ValueError(f"DoughParams.irregularity must be in [0, 0.3), "
                             f"got {self.irregularity!r}")
        if self.extent < 8 * self.cell:
            raise ValueError(f"DoughParams.extent ({self.extent} m) must span at least 8 "
                             f"cells of {self.cell} m")
        if not 1.0 <= self.deposit_gap_cells <= 4.0:
            raise ValueError(f"DoughParams.deposit_gap_cells must be in [1, 4] (cells), "
                             f"got {self.deposit_gap_cells!r}")
        if (1.0 + self.irregularity) * self.initial_radius > 0.45 * self.extent:
            raise ValueError(f"DoughParams.initial_radius ({self.initial_radius} m) does not "
                             f"fit the grid of extent {self.extent} m")
        if self.volume < math.pi * self.initial_radius ** 2 * self.min_thickness:
            raise ValueError(f"DoughParams.volume ({self.volume} m^3) is too small for a "
                             f"dome of initial_radius {self.initial_radius} m thicker than "
                             f"min_thickness {self.min_thickness} m")


@dataclass
class RollingPin:
    """A rolling pin: centre (3,) m, unit axis (3,), radius m and length m (world frame).

    The axis is normalised (here and on every press); it must be near-horizontal (a small
    tilt is handled by projecting it on the table). Mutable so a control loop can move one
    pin in place (``pin.center = ...``); :meth:`HeightFieldDough.press` reads it each call.
    """

    center: np.ndarray
    axis: np.ndarray
    radius: float
    length: float

    def __post_init__(self) -> None:
        self.center = np.asarray(self.center, dtype=float).reshape(3)
        axis = np.asarray(self.axis, dtype=float).reshape(3)
        norm = float(np.linalg.norm(axis))
        if not norm > 0.0:
            raise ValueError("RollingPin.axis must be a non-zero vector")
        axis = axis / norm
        if math.hypot(axis[0], axis[1]) < 0.5:
            raise ValueError(f"RollingPin.axis must be near-horizontal (tilt < 60 deg), "
                             f"got {axis.tolist()}")
        self.axis = axis
        if not self.radius > 0.0:
            raise ValueError(f"RollingPin.radius must be positive, got {self.radius!r}")
        if not self.length > 0.0:
            raise ValueError(f"RollingPin.length must be positive, got {self.length!r}")


@dataclass
class PinContact:
    """What the dough and the table do to the pin in one step (world frame, SI).

    ``force``/``torque``: total on the pin (N, N m about the pin centre), dough plus
    table; ``table_force`` the table's share. ``contact_area``: top-view area of the
    dough cells in contact (m^2); ``max_penetration``: largest pin-dough overlap after
    the step's flow (m); ``flowed_volume``: dough volume moved this step (m^3).
    """

    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))
    contact_area: float = 0.0
    max_penetration: float = 0.0
    flowed_volume: float = 0.0
    table_force: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def in_contact(self) -> bool:
        return self.contact_area > 0.0 or bool(self.table_force[2] > 0.0)


def initial_dome(x: np.ndarray, y: np.ndarray, center_xy: tuple[float, float],
                 params: DoughParams, seed: int) -> np.ndarray:
    """Heights (ny, nx) of a half-ellipsoid dome ``h = H sqrt(1 - (r/a(theta))^2)``.

    ``a(theta) = r0 (1 + e2 cos 2(theta - phi2) + e3 cos 3(theta - phi3))`` with seeded
    phases and ``e2 = irregularity``, ``e3 = irregularity / 3``, so the principal
    directions are well defined and fixed by the seed; ``H`` is scaled so the grid volume
    equals ``params.volume`` (to rounding).
    """
    rng = np.random.default_rng(seed)
    phi2, phi3 = rng.uniform(0.0, 2.0 * math.pi, 2)
    dx = x[None, :] - center_xy[0]
    dy = y[:, None] - center_xy[1]
    r = np.hypot(dx, dy)
    theta = np.arctan2(dy, dx)
    e = params.irregularity
    a = params.initial_radius * (1.0 + e * np.cos(2.0 * (theta - phi2))
                                 + e / 3.0 * np.cos(3.0 * (theta - phi3)))
    shape = np.sqrt(np.clip(1.0 - (r / a) ** 2, 0.0, None))
    return shape * (params.volume / (shape.sum() * params.cell ** 2))


class HeightFieldDough:
    """The dough: heights ``h`` (ny, nx) above the table on the grid ``x`` (nx,), ``y`` (ny,).

    ``press`` is the per-step coupling to the pin; the rest are read-outs (volume, area,
    footprint, principal axes, samples for the camera). ``h`` is a view into a zero-padded
    array (so a pin's footprint stencil never leaves the array); after editing ``h`` in
    place, call :meth:`refresh`.
    """

    def __init__(self, params: DoughParams | None = None,
                 center_xy: tuple[float, float] = (0.0, 0.0), table_z: float = 0.0,
                 seed: int = 0) -> None:
        self.params = params if params is not None else DoughParams()
        p = self.params
        self.table_z = float(table_z)
        self.center_xy = (float(center_xy[0]), float(center_xy[1]))
        n = round(p.extent / p.cell)
        self.cell = p.cell
        self.x = self.center_xy[0] + (np.arange(n) - 0.5 * (n - 1)) * p.cell
        self.y = self.center_xy[1] + (np.arange(n) - 0.5 * (n - 1)) * p.cell
        pad = math.ceil(_PAD / p.cell)
        side = n + 2 * pad
        self._pad, self._side = pad, side
        self._padded = np.zeros((side, side))
        self.h = self._padded[pad:pad + n, pad:pad + n]          # a view
        self.h[:] = initial_dome(self.x, self.y, self.center_xy, p, seed)
        self._init_views()
        self._shares = np.array([[1.0 - p.lateral_fraction], [p.lateral_fraction]])
        self._stencils: dict[tuple[int, float, float], _Stencil] = {}
        self._bins_cache: dict[tuple[float, float], _Bins] = {}
        self.refresh()

    def _init_views(self) -> None:
        """Flat view of the padded heights and the padded grid's cell centres."""
        pad, side = self._pad, self._side
        self._flat = self._padded.reshape(-1)            # a view (C-contiguous)
        self._x0 = self.x[0] - pad * self.cell            # padded grid origin
        self._y0 = self.y[0] - pad * self.cell
        xs = self._x0 + np.arange(side) * self.cell
        ys = self._y0 + np.arange(side) * self.cell
        xx, yy = np.meshgrid(xs, ys)
        self._zf = (xx + 1j * yy).ravel()                 # cell centres x + i y, flat
        self._corner_offsets = np.array([[0], [1], [side], [side + 1]])
        self._arange = np.arange(side * side)
        self._no_cells = np.zeros(0, dtype=np.intp)

    def refresh(self) -> None:
        """Recompute the cached height bounds and the dough's bounding box from ``h``."""
        pad, n = self._pad, self.x.size
        self._row_max = np.zeros(self._side)              # per padded row, an upper bound
        self._row_max[pad:pad + n] = self.h.max(axis=1)
        self._max_bound = float(self._row_max.max())
        rows = np.nonzero(self._row_max > 0.0)[0]
        cols = np.nonzero(self.h.max(axis=0) > 0.0)[0] + pad
        # bounding box [lo, hi) of the cells holding dough, padded indices (grows with flow)
        self._rows = (int(rows[0]), int(rows[-1]) + 1) if rows.size else (pad, pad)
        self._cols = (int(cols[0]), int(cols[-1]) + 1) if cols.size else (pad, pad)

    # -- read-outs -------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.h.shape

    def volume(self) -> float:
        """Dough volume ``sum(h) cell^2`` (m^3)."""
        return float(self.h.sum()) * self.cell ** 2

    def footprint(self, min_height: float = AREA_MIN_HEIGHT) -> np.ndarray:
        """Top-view mask (ny, nx) of the cells where the dough is thicker than ``min_height``."""
        return self.h > min_height

    def area(self, min_height: float = AREA_MIN_HEIGHT) -> float:
        """True top-view area (m^2): cells thicker than ``min_height`` times ``cell^2``."""
        return float(np.count_nonzero(self.h > min_height)) * self.cell ** 2

    def max_height(self) -> float:
        """Largest dough height above the table (m); refreshes the cached bounds."""
        self.refresh()
        return self._max_bound

    def principal_axes(self, min_height: float = AREA_MIN_HEIGHT
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centroid (2,), eigenvalues (2,) and eigenvectors (2, 2) of the footprint.

        From the area moments of the footprint (each cell a uniform square, so its own
        ``cell^2 / 12`` is added): the covariance ``C = M2 / A - c c^T`` (m^2) and its
        eigen-decomposition, largest eigenvalue first; column 0 is the 1st principal
        direction, column 1 the 2nd. Signs are fixed: each column's largest-magnitude
        component is positive (ties: x first).
        """
        mask = self.footprint(min_height)
        if not mask.any():
            raise ValueError(f"no dough thicker than min_height={min_height} m")
        jj, ii = np.nonzero(mask)
        px = self.x[ii]
        py = self.y[jj]
        c = np.array([px.mean(), py.mean()])
        dx = px - c[0]
        dy = py - c[1]
        self_var = self.cell ** 2 / 12.0
        cov = np.array([[np.mean(dx * dx) + self_var, np.mean(dx * dy)],
                        [np.mean(dx * dy), np.mean(dy * dy) + self_var]])
        vals, vecs = np.linalg.eigh(cov)           # ascending
        vals = vals[::-1].copy()
        vecs = vecs[:, ::-1].copy()
        for k in range(2):
            big = int(np.argmax(np.abs(vecs[:, k]) + np.array([1e-12, 0.0])))
            if vecs[big, k] < 0.0:
                vecs[:, k] = -vecs[:, k]
        return c, vals, vecs

    def snapshot(self) -> np.ndarray:
        """A copy of the heights (ny, nx), e.g. for images."""
        return self.h.copy()

    def copy(self) -> HeightFieldDough:
        """An independent copy of this dough (same parameters, grid and heights)."""
        other = object.__new__(HeightFieldDough)
        other.__dict__.update(self.__dict__)
        other._padded = self._padded.copy()
        pad, n = self._pad, self.x.size
        other.h = other._padded[pad:pad + n, pad:pad + n]
        other._flat = other._padded.reshape(-1)
        other._row_max = self._row_max.copy()
        other._bins_cache = {}
        other._stencils = self._stencils           # immutable entries: shared
        return other

    def heights_in_world(self, xs: np.ndarray, ys: np.ndarray, method: str = "bilinear",
                         min_height: float = AREA_MIN_HEIGHT) -> np.ndarray:
        """Dough heights above the table at world points (any matching shapes), 0 off it.

        ``method="bilinear"`` interpolates between cell centres, ``"nearest"`` takes the
        cell's value. Either way a point is dough only where its cell is thicker than
        ``min_height`` (so the sampled footprint is exactly :meth:`footprint` and an image
        sees the same area as :meth:`area`).
        """
        if method not in ("bilinear", "nearest"):
            raise ValueError(f"method must be 'bilinear' or 'nearest', got {method!r}")
        xs = np.asarray(xs, dtype=float)
        ys = np.asarray(ys, dtype=float)
        ny, nx = self.h.shape
        fx = (xs - self.x[0]) / self.cell
        fy = (ys - self.y[0]) / self.cell
        ni = np.rint(fx)
        nj = np.rint(fy)
        inside = (ni >= 0) & (ni < nx) & (nj >= 0) & (nj < ny)
        ni = np.clip(ni, 0, nx - 1).astype(np.intp)
        nj = np.clip(nj, 0, ny - 1).astype(np.intp)
        near = self.h[nj, ni]
        keep = inside & (near > min_height)
        if method == "nearest":
            return np.where(keep, near, 0.0)
        # bilinear on the cell centres; cells beyond the grid are 0
        i0 = np.floor(fx)
        j0 = np.floor(fy)
        tx = fx - i0
        ty = fy - j0
        i0 = i0.astype(np.intp)
        j0 = j0.astype(np.intp)
        value = np.zeros(np.broadcast(xs, ys).shape)
        for di, dj, w in ((0, 0, (1 - tx) * (1 - ty)), (1, 0, tx * (1 - ty)),
                          (0, 1, (1 - tx) * ty), (1, 1, tx * ty)):
            ii = i0 + di
            jj = j0 + dj
            ok = (ii >= 0) & (ii < nx) & (jj >= 0) & (jj < ny)
            value += w * np.where(ok, self.h[np.clip(jj, 0, ny - 1), np.clip(ii, 0, nx - 1)],
                                  0.0)
        return np.where(keep, value, 0.0)

    # -- the pin ---------------------------------------------------------------------------
    def press(self, pin: RollingPin, pin_velocity: np.ndarray, dt: float) -> PinContact:
        """One step of the pin on the dough: flow the dough, return the force on the pin.

        ``pin_velocity`` (3,) m/s is the pin centre's velocity (its horizontal part sets
        the rolling resistance and the forward bias of the flow); ``dt`` (s) the step.
        Costs ~1 comparison when the pin is above the dough; otherwise it works on the
        cells under the pin only (see the module doc for the model).
        """
        if dt < 0.0:
            raise ValueError(f"dt must be >= 0, got {dt!r}")
        c = pin.center
        cx, cy, cz = c.tolist() if type(c) is np.ndarray else (float(v) for v in c)
        a3 = pin.axis.tolist()
        norm = math.sqrt(a3[0] * a3[0] + a3[1] * a3[1] + a3[2] * a3[2])
        a3 = [a3[0] / norm, a3[1] / norm, a3[2] / norm]
        hor = math.hypot(a3[0], a3[1])
        ax, ay = a3[0] / hor, a3[1] / hor          # horizontal axis a; rolling dir u = (-ay, ax)
        slope = a3[2] / hor                        # dz/ds along the projected axis
        half = 0.5 * pin.length * hor              # projected half-length
        rad = float(pin.radius)
        tz = self.table_z
        low = cz - abs(slope) * half - rad         # the pin's lowest point
        # the bare table: a line of springs along the pin's lowest generatrix
        t_fz, t_lever = self._table_line(cz, slope, half, rad) if low < tz else (0.0, 0.0)
        if low >= tz + self._max_bound:
            return _contact(a3, hor, 0.0, 0.0, t_fz, 0.0, 0.0, t_lever, 0.0, 0.0, 0.0, t_fz)
        thr = max(low - tz, 0.0)                    # bare table (h = 0) is not dough
        # candidates: cells of the pin's footprint (a cached stencil) above its lowest point
        g, rows = self._footprint_cells(cx, cy, ax, ay, half, rad)
        if g.size == 0 or thr >= np.maximum.reduce(self._row_max[rows[0]:rows[1]]):
            return self._no_contact(a3, hor, t_fz, t_lever)
        hc = self._flat[g]
        keep = (hc > thr).nonzero()[0]
        if keep.size == 0:
            return self._no_contact(a3, hor, t_fz, t_lever)
        g = g[keep]
        hc = hc[keep]
        # (s + i d) = (z - c) conj(a): axial and rolling-direction coordinates, complex
        sd = self._zf[g]
        sd -= complex(cx, cy)
        sd *= complex(ax, -ay)
        d = sd.imag
        root2 = rad * rad - d * d
        sq = np.sqrt(np.maximum(root2, 0.0))
        # penetration  table_z + h - z_pin,  z_pin = c_z + m s - sqrt(R^2 - d^2)
        pen = hc + sq
        pen += tz - cz
        if slope != 0.0:
            pen -= slope * sd.real
        touch = pen > 0.0
        touch &= root2 > 0.0                        # the footprint's cells are a superset
        touch &= np.abs(sd.real) <= half
        pen *= touch                                # 0 off the contact
        n_touch = int(np.count_nonzero(touch))
        if n_touch == 0:
            return self._no_contact(a3, hor, t_fz, t_lever)
        s = sd.real
        p = self.params
        k = p.contact_stiffness
        # Bingham flow behind the penalty spring:
        #   dh = min((k pen - p_y) dt / eta, pen - p_y / k, h - h_min), clipped at 0
        dh = pen - p.yield_pressure / k
        dh *= min(k * dt / p.viscosity, 1.0)
        hc -= p.min_thickness
        np.minimum(dh, hc, out=dh)
        np.maximum(dh, 0.0, out=dh)
        flowed = 0.0
        flowing = (dh > 0.0).nonzero()[0]
        if flowing.size:
            v_roll = float(ax * pin_velocity[1] - ay * pin_velocity[0])
            flowed = self._flow(g[flowing], sd[flowing], dh[flowing],
                                (ax, ay, cx, cy, half, rad), v_roll, rows)
            pen -= dh
        # pressure after the flow, normal to the cylinder: f_i = p_i A (z - d_i/sqrt(.) u)
        fz_c = pen * (k * self.cell ** 2)
        tilt = np.maximum(sq, _MIN_COS * rad)       # horizontal part d / sqrt(R^2 - d^2)
        np.divide(d, tilt, out=tilt)
        fu_c = fz_c * tilt                          # minus the force along +u
        fz = float(np.add.reduce(fz_c))
        fu = -float(np.add.reduce(fu_c))
        sfz = float(s @ fz_c)
        sfu = -float(s @ fu_c)
        fx, fy = -fu * ay, fu * ax
        lx, ly = -sfu * ay, sfu * ax               # lever sum_i s_i f_i (horizontal part)
        # rolling resistance -mu F_n v/|v| on the horizontal motion, through the axle at
        # the pressure centre
        vx, vy = float(pin_velocity[0]), float(pin_velocity[1])
        if fz > 0.0 and p.rolling_friction > 0.0:
            scale = -p.rolling_friction * fz / math.sqrt(vx * vx + vy * vy + _SPEED_EPS ** 2)
            fx += scale * vx
            fy += scale * vy
            lx += sfz / fz * scale * vx
            ly += sfz / fz * scale * vy
        return _contact(a3, hor, fx, fy, fz + t_fz, lx, ly, sfz + t_lever, n_touch * self.cell ** 2,
                        max(float(np.maximum.reduce(pen)), 0.0), flowed, t_fz)

    # -- internals -------------------------------------------------------------------------
    def _no_contact(self, a3: list[float], hor: float, t_fz: float, t_lever: float
                    ) -> PinContact:
        """The pin touches no dough: refresh stale height bounds, report the table only."""
        if self._max_bound == np.inf:
            self.max_height()
        return _contact(a3, hor, 0.0, 0.0, t_fz, 0.0, 0.0, t_lever, 0.0, 0.0, 0.0, t_fz)

    def _window(self, cx: float, cy: float, ax: float, ay: float, half: float,
                reach: float) -> tuple[int, int, int, int] | None:
        """Padded rows and columns [j0, j1, i0, i1) of the footprint's box in the dough's.

        The footprint: ``|s| <= half`` along the axis, ``|d| < reach`` across it.
        """
        inv = 1.0 / self.cell
        ex = (half * abs(ax) + reach * abs(ay)) * inv
        ey = (half * abs(ay) + reach * abs(ax)) * inv
        fx0 = (cx - self._x0) * inv
        fy0 = (cy - self._y0) * inv
        i0 = max(math.ceil(fx0 - ex - 1e-9), self._cols[0])
        i1 = min(math.floor(fx0 + ex + 1e-9) + 1, self._cols[1])
        j0 = max(math.ceil(fy0 - ey - 1e-9), self._rows[0])
        j1 = min(math.floor(fy0 + ey + 1e-9) + 1, self._rows[1])
        if i0 >= i1 or j0 >= j1:
            return None
        return j0, j1, i0, i1

    def _footprint_cells(self, cx: float, cy: float, ax: float, ay: float, half: float,
                         rad: float) -> tuple[np.ndarray, tuple[int, int, int, int]]:
        """Flat padded indices (sorted) of a superset of the cells under the footprint.

        A cached stencil of the footprint (per axis direction to 0.25 deg, grown to cover
        the centre's offset in its cell) shifted to the pin's centre cell; for a pin too
        long for the padding, the cells of the footprint's bounding box. Also returns the
        rows and columns (j0, j1, i0, i1) the cells span, within the dough's bounding box.
        """
        side = self._side
        ci = round((cx - self._x0) / self.cell)
        cj = round((cy - self._y0) / self.cell)
        stencil = self._stencil(ax, ay, half, rad)
        r = stencil.reach
        if r <= ci < side - r and r <= cj < side - r:
            rows = (max(cj - r, self._rows[0]), min(cj + r + 1, self._rows[1]),
                    max(ci - r, self._cols[0]), min(ci + r + 1, self._cols[1]))
            if rows[0] >= rows[1] or rows[2] >= rows[3]:
                return self._no_cells, rows
            return stencil.flat + (cj * side + ci), rows
        box = self._window(cx, cy, ax, ay, half, rad)
        if box is None:
            return self._no_cells, (0, 0, 0, 0)
        j0, j1, i0, i1 = box
        w = i1 - i0
        q = self._arange[:(j1 - j0) * w]
        return (q // w) * (side - w) + q + (j0 * side + i0), box

    def _stencil(self, ax: float, ay: float, half: float, rad: float) -> _Stencil:
        """The footprint stencil for this axis direction and pin size (cached)."""
        angle = math.atan2(ay, ax) % math.pi                  # the footprint has a 2-fold axis
        key = (round(angle / _STENCIL_STEP), half, rad)
        stencil = self._stencils.get(key)
        if stencil is None:
            if len(self._stencils) > 64:
                self._stencils.clear()
            stencil = _Stencil.build(key[0] * _STENCIL_STEP, half, rad, self.cell, self._side)
            self._stencils[key] = stencil
        return stencil

    def _table_line(self, cz: float, slope: float, half: float, rad: float
                    ) -> tuple[float, float]:
        """The table's penalty on the pin's lowest line: (vertical force, sum s f_z)."""
        kt = self.params.table_stiffness
        if slope == 0.0:
            return kt * (self.table_z - (cz - rad)), 0.0
        s = np.linspace(-half, half, _TABLE_SAMPLES)
        f = kt / _TABLE_SAMPLES * np.maximum(self.table_z - (cz + slope * s - rad), 0.0)
        return float(f.sum()), float(s @ f)

    def _flow(self, g: np.ndarray, sd: np.ndarray, dh: np.ndarray,
              frame: tuple[float, ...], v_roll: float, window: tuple[int, int, int, int]
              ) -> float:
        """Remove ``dh`` from the contact cells ``g`` (flat indices) and deposit it outside.

        ``sd``: the cells' axial and rolling-direction coordinates from the pin centre as
        ``s + i d`` (contiguous complex); ``frame`` = (a_x, a_y, c_x, c_y, half-length, radius) of the pin;
        ``window`` the grid window (j0, j1, i0, i1) holding the contact cells.
        Rolling share ``1 - lateral_fraction``: per axial strip of width ``cell``, at
        ``deposit_gap_cells`` beyond the strip's flowing edges along ``u`` (ahead, ``+u``, a
        share ``1/2 + (forward_share - 1/2) tanh(v_u / share_speed)``, the rest behind).
        Lateral share: per strip along ``u`` (width ``cell``), as far beyond the strip's
        axial flowing edges, half each side. Each deposit is spread bilinearly
        on the 4 cell centres around its point (clamped into the grid; weights sum to 1),
        so the volume is conserved to rounding. Returns the volume moved (m^3).
        """
        ax, ay, cx, cy, half, rad = frame
        p = self.params
        inv = 1.0 / self.cell
        bins = self._bins(half, rad)
        ns, nb = bins.ns, bins.ns + bins.nd
        # bin keys, interleaved per cell: axial strip (rolling share) in [0, ns), strip
        # along u (lateral share) in [ns, nb); each bin measures the other coordinate
        s = sd.real
        d = sd.imag
        keys = np.empty((2, s.size))
        np.add(s, bins.off_s, out=keys[0])
        np.add(d, bins.off_d, out=keys[1])
        keys *= inv
        keys = keys.astype(np.intp).ravel()
        coord = np.concatenate((d, s))              # the extent each bin measures
        # per-bin contact extents (row 0 max, row 1 min), moved out by the gap
        ext = bins.ext_init.copy()
        np.maximum.at(ext[0], keys, coord)
        np.minimum.at(ext[1], keys, coord)
        ext += bins.gaps
        # per-bin deposit heights, split over the two sides (ahead/behind, +a/-a)
        ahead = 0.5 + (p.forward_share - 0.5) * math.tanh(v_roll / p.share_speed)
        share = bins.share
        share[0, :ns] = ahead
        share[1, :ns] = 1.0 - ahead
        weight = (self._shares * dh).ravel()                      # (1 - lf, lf) x dh
        vol = share * np.bincount(keys, weight, nb)               # (2, nb)
        # deposit points in the pin frame, s + i d: (centre, extent) for the axial strips,
        # (extent, centre) for the u-strips; then to grid units f = (c + (s + i d) a - o) / cell
        pts = ext * bins.ext_unit
        pts += bins.centre_pt
        pts = pts.ravel()
        pts *= complex(ax, ay) * inv
        pts += complex((cx - self._x0) * inv, (cy - self._y0) * inv)
        fx = pts.real
        fy = pts.imag
        vol = vol.ravel()
        side, lo, hi = self._side, self._pad, self._pad + self.x.size - 1   # interior
        j0, j1, i0, i1 = window
        near_edge = i0 < lo + 4 or j0 < lo + 4 or i1 > hi - 3 or j1 > hi - 3
        if near_edge:                               # keep every deposit on the grid
            np.clip(fx, lo, hi, out=fx)
            np.clip(fy, lo, hi, out=fy)
        ix = fx.astype(np.intp)
        iy = fy.astype(np.intp)
        if near_edge:
            np.minimum(ix, hi - 1, out=ix)
            np.minimum(iy, hi - 1, out=iy)
        fx = fx - ix                                # fractions within the cell
        fy = fy - iy
        m = vol.size
        wts = np.empty((4, m))                      # corners (0,0), (1,0), (0,1), (1,1)
        upper = vol * fy
        vol -= upper                                # the lower row's share
        np.multiply(vol, fx, out=wts[1])
        np.subtract(vol, wts[1], out=wts[0])
        np.multiply(upper, fx, out=wts[3])
        np.subtract(upper, wts[3], out=wts[2])
        iy *= side
        iy += ix                                    # flat index of the lower-left corner
        idx = (iy + self._corner_offsets).ravel()
        flat = self._flat
        np.subtract.at(flat, g, dh)
        np.add.at(flat, idx, wts.ravel())
        # deposits raise cells: keep the height bounds and the dough's bounding box valid
        # (the receiving cells lie in rows r0..r1-1, columns c0..c1-1)
        r0 = max(int(g[0]) // side - 3, lo)                 # g is sorted
        r1 = min(int(g[-1]) // side + 4, hi + 1)
        c0, c1 = max(window[2] - 3, lo), min(window[3] + 3, hi + 1)   # the stencil's columns
        # the raised rows lose their bound until the pin leaves the dough (see press)
        self._row_max[r0:r1] = np.inf
        self._max_bound = np.inf
        self._rows = (min(self._rows[0], r0), max(self._rows[1], r1))
        self._cols = (min(self._cols[0], c0), max(self._cols[1], c1))
        return float(np.add.reduce(dh)) * self.cell ** 2

    def _bins(self, half: float, rad: float) -> _Bins:
        """The bin layout for a pin of this half-length and radius (cached)."""
        key = (half, rad)
        bins = self._bins_cache.get(key)
        if bins is None:
            bins = _Bins.build(half, rad, self.cell,
                               self.params.deposit_gap_cells * self.cell)
            self._bins_cache = {key: bins}
        return bins


@dataclass(frozen=True)
class _Stencil:
    """Cells (flat offsets from the centre cell, sorted) that may lie under a pin footprint."""

    flat: np.ndarray
    reach: int               # largest |row or column offset|

    @staticmethod
    def build(angle: float, half: float, rad: float, cell: float, side: int) -> _Stencil:
        # grown by the centre's offset in its cell (<= sqrt(2)/2 cell), the angle step
        # (half * step / 2) and a margin
        grow = (0.75 ** 0.5 + 0.25) * cell + half * _STENCIL_STEP
        ax, ay = math.cos(angle), math.sin(angle)
        reach = math.ceil((half + rad + grow) / cell)
        off = np.arange(-reach, reach + 1)
        dj, di = np.meshgrid(off, off, indexing="ij")
        tx, ty = di * cell, dj * cell
        inside = ((np.abs(tx * ax + ty * ay) <= half + grow)
                  & (np.abs(ty * ax - tx * ay) <= rad + grow))
        reach = int(max(np.abs(di[inside]).max(), np.abs(dj[inside]).max()))
        return _Stencil(np.sort((dj * side + di)[inside]), reach)


@dataclass
class _Bins:
    """Bins of the contact cells for the redistribution (one layout per pin size).

    Bins ``[0, ns)`` are axial strips of width ``cell`` (key ``(s + off_s) / cell``),
    ``[ns, ns + nd)`` strips along ``u`` (key ``(d + off_d) / cell``, ``off_d`` includes
    the ``ns`` shift).
    """

    ns: int
    nd: int
    off_s: float
    off_d: float
    ext_unit: np.ndarray     # (nb,) complex: where the extent goes (i d for strips, s)
    centre_pt: np.ndarray    # (nb,) complex: the bin centre as a point (s, or i d)
    is_roll: np.ndarray      # (nb,) True for the axial strips
    ext_init: np.ndarray     # (2, nb) initial max/min extents (finite; empty bins unused)
    gaps: np.ndarray         # (2, 1) +gap for the max side, -gap for the min side
    share: np.ndarray        # (2, nb) scratch: share of each side

    @staticmethod
    def build(half: float, rad: float, cell: float, gap: float) -> _Bins:
        off_s = half + cell
        ns = int(2.0 * off_s / cell) + 1
        nd = int(2.0 * (rad + cell) / cell) + 1
        off_d = rad + cell + ns * cell
        centres = np.concatenate(((np.arange(ns) + 0.5) * cell - off_s,
                                  (np.arange(nd) + 0.5) * cell - (rad + cell)))
        is_roll = np.arange(ns + nd) < ns
        ext_init = np.array([np.where(is_roll, -rad, -half), np.where(is_roll, rad, half)])
        return _Bins(ns, nd, off_s, off_d, np.where(is_roll, 1j, 1.0 + 0j),
                     np.where(is_roll, centres + 0j, 1j * centres), is_roll, ext_init,
                     np.array([[gap], [-gap]]), np.full((2, ns + nd), 0.5))


def _contact(a3: list[float], hor: float, fx: float, fy: float, fz: float, lx: float,
             ly: float, lz: float, area: float, pen: float, flowed: float,
             table_fz: float) -> PinContact:
    """A PinContact from force and lever sums: torque = a x (sum_i s_i f_i) / |a_xy|.

    ``s`` is measured along the projected axis, so the point of force ``i`` is
    ``s_i a / |a_xy|`` from the centre along the axis (its radial offset is parallel to the
    normal force and gives no torque).
    """
    lx, ly, lz = lx / hor, ly / hor, lz / hor
    torque = np.array([a3[1] * lz - a3[2] * ly, a3[2] * lx - a3[0] * lz,
                       a3[0] * ly - a3[1] * lx])
    return PinContact(force=np.array([fx, fy, fz]), torque=torque, contact_area=area,
                      max_penetration=pen, flowed_volume=flowed,
                      table_force=np.array([0.0, 0.0, table_fz]))
