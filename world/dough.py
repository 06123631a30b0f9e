"""A plastic, volume-conserving pizza dough on a height field, rolled by a rolling pin.

The seed's Chapter 2 (Figures 2.1, 2.3): a KUKA LWR holding a rolling pin rolls a dough
ball into a flat disc of a target area; each roll goes along the dough's 2nd principal
direction. DART has no plastic material, so the dough lives here in numpy (DESIGN.md,
"World"): each step the pin's pose goes in, :meth:`HeightFieldDough.press` flows the dough
and returns the force and torque to apply to the pin's DART body.

Model (each in one place, in :meth:`HeightFieldDough.press`, ``_flow`` and ``_shift``):

* **State.** ``h[j, i] >= 0``, the height of the dough's top above the table on a square
  grid of cell centres ``(x[i], y[j])``; volume ``V = sum(h) cell^2`` (plus what is in
  transit in a plug, below). The initial shape is a seeded, slightly irregular
  half-ellipsoid dome (:func:`initial_dome`).
* **Pin.** A cylinder of radius ``R``; its lower surface over the grid is
  ``z_pin = c_z + m s - sqrt(R^2 - d^2)`` for cells with axial coordinate ``|s| <= L/2``
  and horizontal distance ``|d| < R`` to the axis line (``m`` the axis slope: a small
  tilt is handled by projecting the axis on the table). Penetration
  ``delta = table_z + h - z_pin`` where positive.
* **Contact.** Penalty pressure ``p = k delta`` (``contact_stiffness``).
* **Squeeze-flow yield.** The pressure a plastic layer of thickness ``h`` needs to flow
  out from under a contact of width ``w`` grows as the layer thins:
  ``p_flow = p_y (1 + w / (c h))``. This is Prandtl's (1923) solution for a perfectly
  plastic layer squeezed between rough (sticking) plates, the "friction hill": the
  pressure rises linearly from the edges and averages ``2k (1 + w / 4h)``, ``2k = p_y``
  the layer's plane-strain flow stress (e.g. Hill 1950, *The Mathematical Theory of
  Plasticity*, the compression of a block between rough plates; Johnson & Mellor,
  *Engineering Plasticity*): ``c = 4`` (``squeeze_constant``). Per contact cell, ``w``
  is the contact width along the rolling direction ``u`` of the cell's axial strip (its
  contact cells times ``cell``) and ``h`` the layer between the pin's surface and the
  table there (floored at ``min_thickness``). So a thick ball (``h >~ w``) flows at about
  ``p_y`` and the pin sinks in, while a thin sheet under a wide contact needs several
  times more: the pin rides on the dough at the height where the squeezed layer carries
  the hand's force (a 6 mm sheet carries 40 N with the pin > 4 mm off the table).
* **Flow (Bingham plastic in series with the penalty spring).** Where ``p > p_flow`` the
  dough thins at ``dh/dt = -(p - p_flow) / eta`` (``viscosity`` ``eta``, Pa s/m), by no
  more than brings ``p`` back to ``p_flow`` and never below ``min_thickness``; under a
  pin pushed down at a steady rate the pressure settles at ``p = p_flow + eta |dh/dt|``.
* **Redistribution (exact).** A share ``lambda = min((w + b h) / 2L, lateral_fraction)``
  of the volume removed goes sideways: of a ``w x L`` patch (``w`` its mean width along
  ``u``, ``L`` its axial length) the flow leaves by the nearest edge, which is an end for
  ``w / 2L`` of it; a layer thicker than that also bulges out of the ends (``b h``,
  ``h`` the mean layer, ``b = lateral_bulge``: the 3-D flow of a ball, plane strain for a
  sheet). It lands per strip along ``u``, ``deposit_gap_cells`` beyond the strip's axial
  flowing edges, half each side, spread bilinearly on the four cell centres around its
  point. The rest goes along ``u``: ahead (``forward_share`` of it ahead of a moving pin,
  1/2 at rest) and behind, where the dough beyond the contact is pushed out as a rigid
  **plug** (it slides on the floured table; no bow wave piles up against the pin). A
  side's squeezed volume is held until it makes up a whole cell of the plug's motion
  along a grid axis (``_push``; a diagonal roll alternates x and y moves, Bresenham
  style); then every cell of the dough's bounding box beyond the contact edge (half a
  cell out, the whole half-plane) moves one cell and the gap that opens behind the plug
  is refilled with the held volume in the gap's own profile (``_shift``): the dough
  beyond keeps its shape and its far end moves out, so each roll elongates the dough
  along the rolling direction and its principal directions swap from roll to roll. A
  plug thinner than the contact edge takes only its share (the rest piles up just
  outside the contact, thickening it); with no dough beyond the edge (rolling off the far
  end) the volume lands there; when the pin leaves the dough the held volume lands on the
  plug's first few cells (``_flush_side``). Every step conserves the volume to rounding
  (~1e-16 relative; :meth:`HeightFieldDough.volume` counts the held volume).
* **Force on the pin.** ``f = sum_i p_i A (z - d_i / sqrt(R^2 - d_i^2) u)``: the pressure
  acts along the cylinder's normal (``sqrt(R^2 - d^2)`` floored at 0.3 R, so the horizontal
  part is at most ~3 times the vertical), so the front of the contact pushes the pin
  back; plus a rolling resistance ``-mu F_n v / |v|`` on the horizontal motion
  (``rolling_friction``, the axle's share), and the bare table's spring-damper on the
  pin's lowest line, ``max(k_t depth - c_t v_z, 0)`` per point in contact
  (``table_stiffness``, ``table_damping``: it damps a landing and never pulls). Torque
  about the pin centre: ``a x sum_i s_i f_i`` (a normal force passes through the axis, so
  only its axial lever ``s_i`` counts; the rolling resistance acts through the axle of a
  free roller, at the pressure centre): an off-centre contact twists the wrist like the
  real F/T sensor sees it.

Speed: a call reads only the cells under the pin (a cached stencil of its footprint per
axis direction, on a zero-padded copy of the grid so the stencil never leaves the array)
and writes only the cells in contact and the sideways deposit points; a plug moves (a
pass over the dough's bounding box, ~0.1 ms) every ~0.1 s of rolling. A pin above the
dough returns after one comparison with a bound of the heights (the rows a deposit raised
lose their bound until the pin leaves the dough; then all bounds are recomputed). About
0.15 ms a press in contact with the teacher's rolls.

Limits: a rolling pin's contact is its front quarter (no elastic recovery behind it), so
its rolling resistance is about ``tan(theta / 2)`` of the normal force for a contact arc
``theta``: the first roll of a ~60 mm ball, which must cut ~30 mm deep to make headway,
costs 0.3-0.9 x the normal force (the dough's resistance to plowing, not the table), a
rolled-out sheet 0.15-0.4 x. For ``h >> w`` a real plastic body needs up to Prandtl's
punch pressure ``(2 + pi) k`` (folded into ``p_y``). Plugs move in whole cells (2.5 mm
jumps of the dough beyond the contact) and hold up to a cell's worth of volume in transit
(~1-2 % of it, not in ``h``, :meth:`area` or the camera) while the pin is on the dough;
a plug is the whole half-plane beyond the contact, dough beyond the pin's ends included.
Only the pin's lower half is a contact surface; no elastic recovery or slumping under
gravity; the grid's edge is a wall (deposits and plugs stay on the grid, so dough pushed
there piles up): keep the dough well inside ``extent``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

AREA_MIN_HEIGHT = 5e-4      # m: thinner smears are not dough (area, footprint, camera)
_MIN_COS = 0.3              # sqrt(R^2 - d^2) >= 0.3 R in the pressure's direction: |slope| <~ 3
_SPEED_EPS = 1e-3           # m/s: the rolling resistance is smoothed below this speed
_TABLE_SAMPLES = 5          # points along the pin's lowest line for the table penalty
_STENCIL_STEP = math.radians(0.25)   # axis directions sharing a footprint stencil
_HALF_STEP = 1e-3           # m: pin half-lengths (tilted pins) rounded up for the caches
_RIM_EVERY = 8              # flowing steps between measurements of the contact edges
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
    6.5 kPa with the squeeze term (``squeeze_constant`` 4, Prandtl's): the simulated
    teacher (``world.teacher``: 35-65 N at 4 cm/s along the 2nd principal direction) takes
    the ball to >= 0.045 m^2 in 3-4 rolls with the pin riding >= 2 mm above the table, and
    a 6 mm sheet carries 40 N; a touch of a few newtons (a penetration under
    ``p_y / k`` = 0.65 mm) does not flow. ``viscosity`` 2e4 Pa s/m: nearly rate
    independent (a few hundred Pa of excess at rolling speed; more, and the thinning dough
    in front of the pin stiffens and plows). ``contact_stiffness`` 10 MPa/m: 0.65 mm of
    elastic penetration at yield. ``lateral_fraction`` caps the sideways share,
    ``lateral_bulge`` 3 sets how much a thick ball spreads sideways too (the ball's first
    roll widens it ~5 cm while lengthening it ~7-10 cm). ``rolling_friction`` 0.05 (the
    axle's share; the dough's own resistance comes from the contact's geometry) and
    ``table_stiffness`` 1e5 N/m are plausible values; ``table_damping`` 1e3 N s/m damps
    the ~5 kg the arm puts on the table (it rings at ~22 Hz undamped) at ~0.7 of
    critical. ``cell`` 2.5 mm on a 0.40 m grid gives 160 x 160 cells.
    """

    volume: float = ball_volume(0.045)      # m^3
    initial_radius: float = 0.055            # m, footprint radius of the initial dome
    yield_pressure: float = 6.5e3            # Pa, p_y: the flow pressure of a thick layer
    squeeze_constant: float = 4.0            # c in p_flow = p_y (1 + w / (c h)) (Prandtl)
    viscosity: float = 2.0e4                 # Pa s / m: dh/dt = -(p - p_flow) / viscosity
    contact_stiffness: float = 1.0e7         # Pa / m: p = k * penetration
    min_thickness: float = 0.002             # m
    lateral_fraction: float = 0.5            # cap on the share of displaced volume sideways
    lateral_bulge: float = 3.0               # b in the sideways share (w + b h) / 2L
    cell: float = 0.0025                     # m, grid cell size
    extent: float = 0.40                     # m, side of the square grid
    rolling_friction: float = 0.05           # horizontal resistance / normal force (axle)
    table_stiffness: float = 1.0e5           # N / m, the bare table under the pin
    table_damping: float = 1.0e3             # N s / m, on the pin's speed into the table
    deposit_gap_cells: float = 1.6           # cells beyond the flowing edge the dough lands
    forward_share: float = 0.7               # share pushed ahead of a moving pin
    share_speed: float = 0.01                # m/s, speed at which the forward bias sets in
    irregularity: float = 0.03               # relative seeded radius perturbation

    def __post_init__(self) -> None:
        positive = ("volume", "initial_radius", "viscosity", "contact_stiffness", "cell",
                    "extent", "table_stiffness", "share_speed", "squeeze_constant")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"DoughParams.{name} must be a positive finite number, "
                                 f"got {value!r}")
        for name in ("yield_pressure", "min_thickness", "rolling_friction", "table_damping",
                     "lateral_bulge"):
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
    place, call :meth:`refresh`. While a pin is on the dough its plugs may hold a little
    squeezed volume not yet in ``h`` (:meth:`volume` counts it; it lands when the pin
    leaves).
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
        self._stencils: dict[tuple[int, float, float], _Stencil] = {}
        self._last_stencil: tuple[tuple[float, ...] | None, _Stencil | None] = (None, None)
        self._last_bins: tuple[float, float, float, _Bins | None] = (-1.0, -1.0, -1.0, None)
        self._plugs: _Plugs | None = None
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
        self._xs, self._ys = xs, ys                       # padded columns' x, rows' y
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
        """Dough volume ``sum(h) cell^2`` plus what a pin's plugs hold in transit (m^3)."""
        held = 0.0 if self._plugs is None else sum(p.volume for p in self._plugs.side)
        return float(self.h.sum()) * self.cell ** 2 + held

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
        other._stencils = self._stencils           # immutable entries: shared
        if self._plugs is not None:
            other._plugs = _Plugs(tuple(replace(plug, owed=list(plug.owed), need=list(plug.need))
                                        for plug in self._plugs.side), self._plugs.last,
                                  self._plugs.steps, self._plugs.rim)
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
        t_fz, t_lever = (self._table_line(cz, slope, half, rad, float(pin_velocity[2]))
                         if low < tz else (0.0, 0.0))
        if low >= tz + self._max_bound:
            if self._plugs is not None:
                self._flush()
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
        tk = touch.nonzero()[0]
        n_touch = tk.size
        if n_touch == 0:
            return self._no_contact(a3, hor, t_fz, t_lever)
        g = g[tk]                                   # from here on: the contact cells only
        hc = hc[tk]
        sd = sd[tk]
        pen = pen[tk]
        sq = sq[tk]
        s = sd.real
        d = sd.imag
        p = self.params
        k = p.contact_stiffness
        # squeeze-flow yield: p_flow = p_y (1 + w / (c h)), w the contact width along u of
        # the cell's axial strip (its cell count times a cell), h the gap between the pin's
        # surface and the table there (the layer being squeezed)
        bins = self._bins(half, rad)
        strip = s + bins.off_s
        strip *= 1.0 / self.cell
        strip = strip.astype(np.intp)
        counts = np.bincount(strip, None, bins.ns)
        width = counts[strip]
        thick = hc - pen
        np.maximum(thick, p.min_thickness, out=thick)
        gap = float(np.add.reduce(thick)) / n_touch          # mean layer thickness (m)
        thick *= p.squeeze_constant / self.cell
        np.divide(width, thick, out=thick)
        thick += 1.0
        # Bingham flow behind the penalty spring:
        #   dh = min((k pen - p_flow) dt / eta, pen - p_flow / k, h - h_min), clipped at 0
        thick *= p.yield_pressure / k
        dh = pen - thick
        dh *= min(k * dt / p.viscosity, 1.0)
        hc -= p.min_thickness
        np.minimum(dh, hc, out=dh)
        np.maximum(dh, 0.0, out=dh)
        flowed = 0.0
        flowing = (dh > 0.0).nonzero()[0]
        if flowing.size:
            v_roll = float(ax * pin_velocity[1] - ay * pin_velocity[0])
            # sideways share: the part of a w x L patch nearer its ends, w / 2L, where a
            # layer of thickness h also bulges out of the ends: (w + h) / 2L (capped)
            span = float(np.count_nonzero(counts))
            lateral = min(0.5 * (n_touch / span + p.lateral_bulge * gap / self.cell) / span,
                          p.lateral_fraction)
            flowed = self._flow(g[flowing], sd[flowing], dh[flowing],
                                hc[flowing] + p.min_thickness, strip[flowing],
                                (ax, ay, cx, cy, half, rad), v_roll, lateral)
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
        if self._plugs is not None:
            self._flush()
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
        query = (ax, ay, half, rad)
        if self._last_stencil[0] == query:                   # the pin did not turn
            return self._last_stencil[1]
        angle = math.atan2(ay, ax) % math.pi                  # the footprint has a 2-fold axis
        half = math.ceil(half / _HALF_STEP) * _HALF_STEP     # a tilting pin: one stencil
        key = (round(angle / _STENCIL_STEP), half, rad)
        stencil = self._stencils.get(key)
        if stencil is None:
            if len(self._stencils) > 64:
                self._stencils.clear()
            stencil = _Stencil.build(key[0] * _STENCIL_STEP, half, rad, self.cell, self._side)
            self._stencils[key] = stencil
        self._last_stencil = (query, stencil)
        return stencil

    def _table_line(self, cz: float, slope: float, half: float, rad: float, vz: float
                    ) -> tuple[float, float]:
        """The table's penalty on the pin's lowest line: (vertical force, sum s f_z).

        A spring-damper per point of the line in contact, ``k_t depth - c_t v_z``, clipped
        at 0 (the table pushes, never pulls); ``v_z`` the pin centre's vertical speed.
        """
        p = self.params
        kt, ct = p.table_stiffness, p.table_damping
        if slope == 0.0:
            return max(kt * (self.table_z - (cz - rad)) - ct * vz, 0.0), 0.0
        s = np.linspace(-half, half, _TABLE_SAMPLES)
        depth = self.table_z - (cz + slope * s - rad)
        f = np.where(depth > 0.0, np.maximum(kt * depth - ct * vz, 0.0), 0.0) / _TABLE_SAMPLES
        return float(f.sum()), float(s @ f)

    def _flow(self, g: np.ndarray, sd: np.ndarray, dh: np.ndarray, hc: np.ndarray,
              strip: np.ndarray, frame: tuple[float, ...], v_roll: float, lateral: float
              ) -> float:
        """Remove ``dh`` from the contact cells ``g`` (flat indices) and put it elsewhere.

        ``sd``: the cells' axial and rolling-direction coordinates from the pin centre as
        ``s + i d`` (contiguous complex); ``hc`` their heights before the flow; ``strip``
        their axial strip keys; ``frame`` = (a_x, a_y, c_x, c_y, half-length, radius);
        ``lateral`` the sideways share. Sideways: per strip along ``u`` (width ``cell``),
        ``deposit_gap_cells`` beyond the strip's axial flowing edges, half each side,
        spread bilinearly (:meth:`_deposit`). The rest, ahead (``+u``, a share ``1/2 +
        (forward_share - 1/2) tanh(v_u / share_speed)``) and behind: into the plug on
        that side (:meth:`_push`). Returns the volume moved (m^3).
        """
        ax, ay, cx, cy, half, rad = frame
        p = self.params
        cell = self.cell
        inv = 1.0 / cell
        flat = self._flat
        s = sd.real
        d = sd.imag
        moved = float(np.add.reduce(dh))
        if lateral > 0.0:
            bins = self._bins(half, rad)
            keys = d + bins.off_d
            keys *= inv
            keys = keys.astype(np.intp)                   # strip along u
            ext = bins.ext_init.copy()                    # (2, nd): axial max, min
            np.maximum.at(ext[0], keys, s)
            np.minimum.at(ext[1], keys, s)
            ext += bins.gaps
            pts = ext + bins.centre_d                     # s + i d, pin frame
            pts *= complex(ax, ay) * inv                  # grid units
            pts += complex((cx - self._x0) * inv, (cy - self._y0) * inv)
            vol = np.bincount(keys, dh, bins.nd)
            vol *= 0.5 * lateral
            reach = ((half * abs(ax) + rad * abs(ay)) * inv + 3.0,
                     (half * abs(ay) + rad * abs(ax)) * inv + 3.0)
            fx0, fy0 = (cx - self._x0) * inv, (cy - self._y0) * inv
            box = (int(fy0 - reach[1]), int(fy0 + reach[1]) + 2,
                   int(fx0 - reach[0]), int(fx0 + reach[0]) + 2)
            self._deposit(pts.ravel(), np.concatenate((vol, vol)), box, g, dh)
        else:
            np.subtract.at(flat, g, dh)
        # the rolling share pushes the plugs ahead and behind
        plugs = self._plugs
        if plugs is None:
            plugs = self._plugs = _Plugs()
        plugs.last = (sd, dh, strip, frame)
        rolling = (1.0 - lateral) * moved * cell * cell
        if rolling <= 0.0:
            return moved * cell * cell
        if plugs.steps % _RIM_EVERY == 0:       # the contact edges' cross-sections, int h ds
            rim = 1.5 * cell
            front, back = float(np.maximum.reduce(d)), float(np.minimum.reduce(d))
            plugs.rim = (float(np.add.reduce(hc, where=d >= front - rim)) * cell / 1.5,
                         float(np.add.reduce(hc, where=d <= back + rim)) * cell / 1.5)
        plugs.steps += 1
        ahead = 0.5 + (p.forward_share - 0.5) * math.tanh(v_roll / p.share_speed)
        if ahead > 0.0:
            self._push(plugs.side[0], ahead * rolling, plugs.rim[0], frame)
        if ahead < 1.0:
            self._push(plugs.side[1], (1.0 - ahead) * rolling, plugs.rim[1], frame)
        return moved * cell * cell

    def _bow(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Points (grid units) just outside the last contact on side ``k`` (0: +u, 1: -u):
        per axial strip, ``deposit_gap_cells`` and one and two cells more beyond its
        flowing edge, and their weights (a third of what the strip squeezed out, each):
        where a plug's volume lands when there is none to take it."""
        sd, dh, strip, frame = self._plugs.last
        ax, ay, cx, cy, half, rad = frame
        bins = self._bins(half, rad)
        inv = 1.0 / self.cell
        d = sd.imag
        out = self.params.deposit_gap_cells * self.cell
        if k == 0:
            ext = np.full(bins.ns, -rad)
            np.maximum.at(ext, strip, d)
        else:
            ext = np.full(bins.ns, rad)
            np.minimum.at(ext, strip, d)
            out = -out
        step = math.copysign(self.cell, out)
        pts = bins.centre_s + 1j * (ext + np.array([[out], [out + step], [out + 2 * step]]))
        pts *= complex(ax, ay) * inv
        pts += complex((cx - self._x0) * inv, (cy - self._y0) * inv)
        weights = np.bincount(strip, dh, bins.ns)
        return pts.ravel(), np.concatenate((weights, weights, weights))

    def _push(self, plug: _Plug, volume: float, area: float, frame: tuple[float, ...]
              ) -> None:
        """Add ``volume`` (m^3) squeezed out on ``plug``'s side (``plug.sign`` +1: +u, -1: -u).

        The dough beyond the contact on that side is pushed out as a rigid plug (it slides
        on the floured table): the squeezed volume is held (``_plugs``, counted in
        :meth:`volume`) until it makes up a whole cell of the plug's motion along a grid
        axis; then the plug moves one cell (:meth:`_shift`) and the held volume refills
        the gap it leaves. ``area``: the contact edge's cross-section (``int h ds``, m^2);
        a plug thinner than that takes only its share, the rest piles up just outside the
        contact (which thickens the plug).
        """
        cell = self.cell
        if plug.area <= 0.0:
            plug.area = max(area, self.params.min_thickness * cell)
        if area > plug.area:
            into = plug.area / area
            pts, weights = self._bow(0 if plug.sign > 0.0 else 1)
            total = float(np.add.reduce(weights))
            if total > 0.0:
                weights *= (1.0 - into) * volume / (total * cell * cell)
                self._deposit(pts, weights)
                volume *= into
        plug.volume += volume
        move = plug.sign * volume / plug.area
        owed = plug.owed
        owed[0] -= move * frame[1]                  # the plug's motion along u = (-a_y, a_x)
        owed[1] += move * frame[0]
        if plug.volume > 3.0 * plug.area * cell:    # behind: catch up on the main axis
            main = 0 if abs(frame[1]) > abs(frame[0]) else 1
            owed[main] = math.copysign(max(abs(owed[main]), cell), owed[main] or plug.sign)
        for axis in (0, 1):
            if abs(owed[axis]) >= cell and plug.volume >= plug.need[axis]:
                step = 1 if owed[axis] > 0.0 else -1
                if self._shift(plug, axis, step, frame):
                    owed[axis] -= step * cell
                    plug.need[axis] = 0.0

    def _edge(self, plug: _Plug) -> float:
        """The last contact's extent along ``u`` on ``plug``'s side (m, from the pin's axis)."""
        d = self._plugs.last[0].imag
        return float(np.maximum.reduce(d) if plug.sign > 0.0 else np.minimum.reduce(d))

    def _shift(self, plug: _Plug, axis: int, step: int, frame: tuple[float, ...]) -> bool:
        """Move the plug (the dough beyond the contact's edge on its side) one cell along
        grid ``axis`` (0: x, 1: y) by ``step`` and refill the gap with its held volume.

        The plug: the cells of the dough's bounding box beyond the contact edge (by half a
        cell; the whole half-plane, so the plug has no sides to tear along). Cells on the
        grid's last row/column do not move (the wall). The gap cells (plug cells nothing moved into) get back what they held,
        from the held volume (scaled down if it holds less). With less dough beyond the
        edge than is held there is no plug: the held volume lands on :meth:`_flush`'s
        points (in front of the contact) instead. A shift along the main direction that
        would need more than is held waits (returns False; the gap's volume becomes the
        plug's cross-section estimate). Conserves the volume exactly (to rounding).
        """
        ax, ay, cx, cy = frame[:4]
        sign, edge = plug.sign, self._edge(plug)
        lo, hi = self._pad, self._pad + self.x.size          # interior [lo, hi)
        j0, j1 = self._rows
        i0, i1 = self._cols
        # the rows and columns of the dough's box that reach beyond the edge (a half-plane)
        thr = sign * edge + 0.5 * self.cell
        across_y = sign * ax * (self._ys[j0:j1] - cy)
        across_x = -sign * ay * (self._xs[i0:i1] - cx)
        rows = np.nonzero(across_y > thr - max(across_x[0], across_x[-1]))[0]
        cols = np.nonzero(across_x > thr - max(across_y[0], across_y[-1]))[0]
        if rows.size == 0 or cols.size == 0:
            self._flush_side(plug)
            return True
        j0, j1 = j0 + int(rows[0]), j0 + int(rows[-1]) + 1
        i0, i1 = i0 + int(cols[0]), i0 + int(cols[-1]) + 1
        if axis == 0:
            i0, i1 = (i0, min(i1 + 1, hi)) if step > 0 else (max(i0 - 1, lo), i1)
        else:
            j0, j1 = (j0, min(j1 + 1, hi)) if step > 0 else (max(j0 - 1, lo), j1)
        if i1 - i0 < 2 or j1 - j0 < 2:
            self._flush_side(plug)
            return True
        d = self._across(j0, j1, i0, i1, ax, ay, cx, cy)
        region = sign * d > thr
        # the wall: the window's last row/column in the direction of motion stays
        wall = (slice(None), -1 if step > 0 else 0) if axis == 0 else (-1 if step > 0 else 0,)
        region[wall] = False
        h = self._padded[j0:j1, i0:i1]
        moved = h * region
        if float(moved.sum()) * self.cell ** 2 < plug.volume:     # no plug to push
            self._flush_side(plug)
            return True
        dst = [slice(None), slice(None)]
        src = [slice(None), slice(None)]
        dim = 1 - axis                                  # array dimension of grid axis
        dst[dim] = slice(1, None) if step > 0 else slice(None, -1)
        src[dim] = slice(None, -1) if step > 0 else slice(1, None)
        dst, src = tuple(dst), tuple(src)
        gap = region.copy()
        gap[dst] &= ~region[src]                        # plug cells nothing moves into
        old = moved[gap]
        held = float(old.sum()) * self.cell ** 2
        comp = abs(ay) if axis == 0 else abs(ax)        # the shift's share of u
        if comp > 0.3:                                  # measure the cross-section
            plug.area = held / (self.cell * comp)
        if held > plug.volume:                          # not enough held yet: wait
            plug.need[axis] = held
            return False
        h -= moved
        h[dst] += moved[src]
        refill = min(plug.volume, held)
        if held > 0.0:
            h[gap] += old * (refill / held)
            plug.volume -= refill
        self._row_max[j0:j1] = np.inf
        self._max_bound = np.inf
        self._rows = (min(self._rows[0], j0), max(self._rows[1], j1))
        self._cols = (min(self._cols[0], i0), max(self._cols[1], i1))
        return True

    def _across(self, j0: int, j1: int, i0: int, i1: int, ax: float, ay: float, cx: float,
                cy: float) -> np.ndarray:
        """``d`` (along ``u`` from the pin centre) of the cells in rows j0:j1, columns i0:i1."""
        return ((self._ys[j0:j1] - cy) * ax)[:, None] - ((self._xs[i0:i1] - cx) * ay)[None, :]

    def _flush(self) -> None:
        """The pin left the dough: land the plugs' held volume (:meth:`_flush_side`)."""
        for k, plug in enumerate(self._plugs.side):
            if plug.volume > 0.0:
                self._flush_side(plug, k)
        self._plugs = None

    def _flush_side(self, plug: _Plug, k: int | None = None) -> None:
        """Land a plug's held volume: on the plug's first few cells beyond the contact edge
        in proportion to what they hold (a little thicker, not a ridge), or, with no dough
        there, just outside the last contact (:meth:`_bow`: the dough piles up there)."""
        volume, plug.volume = plug.volume, 0.0
        if k is None:
            k = 0 if plug.sign > 0.0 else 1
        ax, ay, cx, cy = self._plugs.last[3][:4]
        edge = self._edge(plug)
        j0, j1 = self._rows
        i0, i1 = self._cols
        if j1 > j0 and i1 > i0:
            out = self._across(j0, j1, i0, i1, ax, ay, cx, cy)
            out *= plug.sign
            out -= plug.sign * edge
            band = (out > 0.5 * self.cell) & (out <= 4.5 * self.cell)
            h = self._padded[j0:j1, i0:i1]
            there = h * band
            held = float(there.sum()) * self.cell ** 2
            if held > volume:
                h += there * (volume / held)
                self._row_max[j0:j1] = np.inf
                self._max_bound = np.inf
                return
        pts, weights = self._bow(k)
        total = float(np.add.reduce(weights))
        heights = volume / self.cell ** 2
        if total > 0.0:
            self._deposit(pts, weights * (heights / total))
        else:
            self._deposit(pts[:1], np.array([heights]))

    def _deposit(self, pts: np.ndarray, vol: np.ndarray,
                 box: tuple[int, int, int, int] | None = None,
                 g: np.ndarray | None = None, dh: np.ndarray | None = None) -> None:
        """Add volumes ``vol`` (in cell heights: m^3 / cell^2) at points ``pts`` (grid units
        x + i y, padded grid), each spread bilinearly on the 4 cell centres around it
        (clamped into the grid; weights sum to 1, so the volume is conserved to rounding);
        and, in the same pass, take ``dh`` from the cells ``g``. ``box``: rows and columns
        (j0, j1, i0, i1) known to hold the receiving cells (else they are computed)."""
        lo, hi = self._pad, self._pad + self.x.size - 1 - 1e-9        # interior
        if box is None or box[0] <= lo or box[2] <= lo or box[1] >= hi or box[3] >= hi:
            fx = np.maximum(pts.real, lo)               # keep every deposit on the grid
            np.minimum(fx, hi, out=fx)
            fy = np.maximum(pts.imag, lo)
            np.minimum(fy, hi, out=fy)
        else:                                           # well inside: nothing to clamp
            fx = pts.real.copy()
            fy = pts.imag.copy()
        ix = fx.astype(np.intp)
        iy = fy.astype(np.intp)
        fx -= ix                                    # fractions within the cell
        fy -= iy
        n = vol.size
        m = 4 * n + (0 if g is None else g.size)
        wts = np.empty(m)                           # corners (0,0), (1,0), (0,1), (1,1)
        corner = wts[:4 * n].reshape(4, n)
        np.multiply(vol, fy, out=corner[2])         # the upper row's share
        np.subtract(vol, corner[2], out=corner[0])
        np.multiply(corner[:3:2], fx, out=corner[1::2])
        corner[:3:2] -= corner[1::2]
        if box is None:
            box = (int(np.minimum.reduce(iy)), int(np.maximum.reduce(iy)) + 2,
                   int(np.minimum.reduce(ix)), int(np.maximum.reduce(ix)) + 2)
        iy *= self._side
        iy += ix                                    # flat index of the lower-left corner
        idx = np.empty(m, dtype=np.intp)
        np.add(iy, self._corner_offsets, out=idx[:4 * n].reshape(4, n))
        if g is not None:
            idx[4 * n:] = g
            np.negative(dh, out=wts[4 * n:])
        np.add.at(self._flat, idx, wts)
        self._raised(box)

    def _raised(self, box: tuple[int, int, int, int]) -> None:
        """Cells in rows box[0]:box[1], columns box[2]:box[3] may have been raised: keep the
        height bounds and the dough's bounding box valid (the raised rows lose their bound
        until the pin leaves the dough, see press)."""
        top = self._pad + self.x.size
        r0, r1 = max(box[0], self._pad), min(box[1], top)
        c0, c1 = max(box[2], self._pad), min(box[3], top)
        self._row_max[r0:r1] = np.inf
        self._max_bound = np.inf
        self._rows = (min(self._rows[0], r0), max(self._rows[1], r1))
        self._cols = (min(self._cols[0], c0), max(self._cols[1], c1))

    def _bins(self, half: float, rad: float) -> _Bins:
        """The bin layout for a pin of this half-length (or a little more) and radius
        (cached)."""
        last = self._last_bins
        if last[0] == half and last[1] == rad:              # the pin did not tilt
            return last[3]
        rounded = math.ceil(half / _HALF_STEP) * _HALF_STEP
        if last[2] == rounded and last[1] == rad:
            bins = last[3]
        else:
            bins = _Bins.build(rounded, rad, self.cell, self.params.deposit_gap_cells * self.cell)
        self._last_bins = (half, rad, rounded, bins)
        return bins


@dataclass
class _Plug:
    """The dough pushed out on one side of the contact (see ``HeightFieldDough._push``)."""

    volume: float = 0.0                  # m^3 squeezed out, not yet landed
    area: float = 0.0                    # m^2, the plug's cross-section along u (estimate)
    owed: list[float] = field(default_factory=lambda: [0.0, 0.0])   # m of motion, x and y
    need: list[float] = field(default_factory=lambda: [0.0, 0.0])   # m^3 a shift waits for
    sign: float = 1.0                    # +1: the +u side, -1: the -u side


@dataclass
class _Plugs:
    """The plugs on the +u (``side[0]``) and -u (``side[1]``) sides of a pin in contact,
    and the last flow (contact cells ``s + i d``, ``dh``, strip keys, pin frame)."""

    side: tuple[_Plug, _Plug] = field(default_factory=lambda: (_Plug(), _Plug(sign=-1.0)))
    last: tuple = ()
    steps: int = 0                       # flowing steps so far (the rims are re-measured)
    rim: tuple[float, float] = (0.0, 0.0)   # m^2, the contact edges' int h ds (+u, -u)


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


@dataclass(frozen=True)
class _Bins:
    """Strips of the contact cells for the redistribution (one layout per pin size).

    ``ns`` axial strips of width ``cell`` (key ``(s + off_s) / cell``, centres
    ``centre_s``) and ``nd`` strips along ``u`` (key ``(d + off_d) / cell``, centres
    ``i centre_d``, initial axial extents ``ext_init`` (max, min), ``gaps`` = (+gap, -gap)).
    """

    ns: int
    nd: int
    off_s: float
    off_d: float
    centre_s: np.ndarray     # (ns,) s of the axial strips' centres
    centre_d: np.ndarray     # (nd,) complex i d of the u-strips' centres
    ext_init: np.ndarray     # (2, nd) initial max/min axial extents (empty strips unused)
    gaps: np.ndarray         # (2, 1)

    @staticmethod
    def build(half: float, rad: float, cell: float, gap: float) -> _Bins:
        off_s = half + cell
        ns = int(2.0 * off_s / cell) + 1
        off_d = rad + cell
        nd = int(2.0 * off_d / cell) + 1
        centre_s = (np.arange(ns) + 0.5) * cell - off_s
        centre_d = 1j * ((np.arange(nd) + 0.5) * cell - off_d)
        ext_init = np.array([np.full(nd, -half), np.full(nd, half)])
        return _Bins(ns, nd, off_s, off_d, centre_s, centre_d, ext_init,
                     np.array([[gap], [-gap]]))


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
