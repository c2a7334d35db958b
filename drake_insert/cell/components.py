"""Components to insert and the board they go into, their defects and their perception.

Frames (monogram notation):
  B  board frame: origin at the centre of the hole grid on the board's top surface, z up.
  S  socket frame: origin at the centre of the pin grid in the plane of the nominal pin
     tips, z along the pins from tip to body (up while inserting), x along the rows.
When the socket is aligned with the board, R_BS = I, and a centred insertion has
p_BS = (0, 0, -depth). All offsets below are horizontal (x, y), in metres.
"""

import math
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from drake_insert.common.validation import Check, CheckFinite


@dataclass
class PinSpec:
    """One pin (or locating peg) in S: its axis position, diameter, length (tip to body)
    and an optional tip chamfer (recorded; with the grasp rigid in x and y a chamfer does
    not widen the tolerance, so feasibility does not use it)."""

    x_m: float = 0.0
    y_m: float = 0.0
    diameter_m: float = 0.0006
    length_m: float = 0.003
    tip_chamfer_m: float = 0.0

    def Validate(self, path: str = "pin") -> None:
        Check(self.diameter_m > 0, f"{path}.diameter_m", self.diameter_m, "> 0")
        Check(self.length_m > 0, f"{path}.length_m", self.length_m, "> 0")
        Check(
            0 <= self.tip_chamfer_m < min(0.5 * self.diameter_m, self.length_m),
            f"{path}.tip_chamfer_m",
            self.tip_chamfer_m,
            ">= 0 and smaller than the pin radius and length",
        )


@dataclass
class ComponentSpec:
    """A multi-pin component: pins (and optional locating pegs) under a box-shaped body.

    The pins are `pins` when given, else the rows × columns grid below (the paper's
    socket); `pegs` are non-electrical pins that are never bent. A `footprint`
    (a KiCad .kicad_mod file with its part YAML beside it, cell/footprints.py) fills
    pins, pegs and body when the scenario is loaded. Every per-pin array (positions,
    radii, tolerances, the instance's offsets) lists the pins, then the pegs."""

    rows: int = 2
    columns: int = 4
    # Pin-to-pin distance along a row (x) and between rows (y).
    pitch_along_row_m: float = 0.00254
    pitch_across_rows_m: float = 0.00762
    pin_diameter_m: float = 0.0006
    pin_length_m: float = 0.003
    # Body box size (x, y, z), sitting on top of the pins.
    body_size_m: list[float] = field(default_factory=lambda: [0.0125, 0.0100, 0.0040])
    body_mass_kg: float = 0.002
    # Explicit pins and locating pegs (S frame); empty pins: the grid above.
    pins: list[PinSpec] = field(default_factory=list)
    pegs: list[PinSpec] = field(default_factory=list)
    # Centre of the body box in S (x, y); the grasp holds the top of the body there.
    body_offset_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    # A KiCad footprint (path to a .kicad_mod; its part YAML beside it), "" for none.
    footprint: str = ""

    @property
    def pin_radius_m(self) -> float:
        """The grid's pin radius (per-pin radii: pin_radii_m)."""
        return 0.5 * self.pin_diameter_m

    def AllPins(self) -> list[PinSpec]:
        """The pins (explicit, or the grid expanded row-major), then the pegs."""
        if self.pins:
            return [*self.pins, *self.pegs]
        xy = grid_xy(self.rows, self.columns, self.pitch_along_row_m, self.pitch_across_rows_m)
        grid = [PinSpec(float(x), float(y), self.pin_diameter_m, self.pin_length_m) for x, y in xy]
        return [*grid, *self.pegs]

    @property
    def num_pins(self) -> int:
        """Pins plus pegs: the length of every per-pin array."""
        return (len(self.pins) if self.pins else self.rows * self.columns) + len(self.pegs)

    def nominal_pin_xy_m(self) -> np.ndarray:
        """Nominal pin axis positions p_S (num_pins × 2): the grid row-major, centred on
        the grid, or the explicit pins; then the pegs."""
        if not self.pins and not self.pegs:
            return grid_xy(self.rows, self.columns, self.pitch_along_row_m, self.pitch_across_rows_m)
        return np.array([[p.x_m, p.y_m] for p in self.AllPins()], dtype=float).reshape(-1, 2)

    def pin_radii_m(self) -> np.ndarray:
        """(num_pins,) pin radii."""
        return np.array([0.5 * p.diameter_m for p in self.AllPins()], dtype=float)

    def pin_lengths_m(self) -> np.ndarray:
        """(num_pins,) pin lengths from the body's underside to the tip."""
        return np.array([p.length_m for p in self.AllPins()], dtype=float)

    @property
    def max_pin_length_m(self) -> float:
        """The longest pin: the body's underside is this far above S (the tip plane of
        the longest pins)."""
        return float(np.max(self.pin_lengths_m())) if self.pins or self.pegs else self.pin_length_m

    def bendable(self) -> np.ndarray:
        """(num_pins,) True for the pins the defect model bends (not the pegs)."""
        return np.arange(self.num_pins) < self.num_pins - len(self.pegs)

    @property
    def smallest_pitch_m(self) -> float:
        """The pitch that bounds pin and hole diameters (the row pitch counts with one row)."""
        return min(self.pitch_along_row_m, self.pitch_across_rows_m if self.rows > 1 else math.inf)

    def Validate(self, path: str = "component") -> None:
        CheckFinite(self, path)
        Check(1 <= self.rows <= 64, f"{path}.rows", self.rows, "an integer in [1, 64]")
        Check(1 <= self.columns <= 64, f"{path}.columns", self.columns, "an integer in [1, 64]")
        # Through-hole components: pins and pitches of millimetres, bodies of centimetres.
        for name, high in (
            ("pitch_along_row_m", 0.05),
            ("pitch_across_rows_m", 0.05),
            ("pin_diameter_m", 0.005),
            ("pin_length_m", 0.05),
            ("body_mass_kg", 10.0),
        ):
            value = getattr(self, name)
            Check(0 < value <= high, f"{path}.{name}", value, f"in (0, {high:g}]")
        Check(len(self.body_size_m) == 3, f"{path}.body_size_m", self.body_size_m, "3 values (x, y, z)")
        Check(all(0 < v <= 0.2 for v in self.body_size_m), f"{path}.body_size_m", self.body_size_m, "sizes in (0, 0.2] m")
        Check(
            self.pin_diameter_m < self.smallest_pitch_m,
            f"{path}.pin_diameter_m",
            self.pin_diameter_m,
            "smaller than the pin pitch",
        )
        # The body sits on the pins: its outline covers the whole pin grid (pin edges included);
        # explicit pins (a footprint) are checked against the board by cell.parts.
        if not self.pins:
            grid = [
                (self.columns - 1) * self.pitch_along_row_m + self.pin_diameter_m,
                (self.rows - 1) * self.pitch_across_rows_m + self.pin_diameter_m,
            ]
            Check(
                self.body_size_m[0] >= grid[0] and self.body_size_m[1] >= grid[1],
                f"{path}.body_size_m",
                self.body_size_m,
                f"x, y at least the pin grid's outline [{grid[0]:.6g}, {grid[1]:.6g}] m",
            )
        for i, pin in enumerate(self.pins):
            pin.Validate(f"{path}.pins[{i}]")
        for i, peg in enumerate(self.pegs):
            peg.Validate(f"{path}.pegs[{i}]")
        Check(len(self.body_offset_m) == 2, f"{path}.body_offset_m", self.body_offset_m, "2 values (x, y)")


@dataclass
class BoardSpec:
    """A printed circuit board with one through hole under each nominal pin position."""

    hole_diameter_m: float = 0.0010
    thickness_m: float = 0.0016
    # Board outline (x, y).
    size_m: list[float] = field(default_factory=lambda: [0.040, 0.030])
    # True pose of B in world: position of the hole-grid centre on the top surface, and yaw.
    position_m: list[float] = field(default_factory=lambda: [0.65, 0.20, 0.10])
    yaw_rad: float = 0.0
    # Polygon facets per hole (the rigid hole wall's regular polygon, inscribed circle at
    # the drill radius).
    hole_facets: int = 16
    # The board's proximity geometry in hydroelastic contact: "mesh" (one rigid surface
    # mesh with the polygonal holes, cell/models.board_surface_mesh) or "boxes" (the
    # tangent boxes of board_boxes, what point contact always uses: Drake takes a mesh's
    # convex hull for point contact). The same solid either way.
    hydroelastic_geometry: str = "mesh"

    # One drill per pin (the component's pins, then its pegs); empty: hole_diameter_m
    # for every pin.
    hole_diameters_m: list[float] = field(default_factory=list)

    @property
    def hole_radius_m(self) -> float:
        """The one hole radius of a board without per-pin drills (hole_radii_m)."""
        return 0.5 * self.hole_diameter_m

    def hole_radii_m(self, num_pins: int) -> np.ndarray:
        """(num_pins,) the radius of each pin's hole."""
        if self.hole_diameters_m:
            return 0.5 * np.asarray(self.hole_diameters_m, dtype=float)
        return np.full(num_pins, self.hole_radius_m)

    def Validate(self, path: str = "board") -> None:
        CheckFinite(self, path)
        for name, high in (("hole_diameter_m", 0.01), ("thickness_m", 0.01)):
            Check(0 < getattr(self, name) <= high, f"{path}.{name}", getattr(self, name), f"in (0, {high:g}] m")
        Check(len(self.position_m) == 3, f"{path}.position_m", self.position_m, "3 values (x, y, z)")
        # Within the UR10's reach (1.3 m from the base axis; the base is at the world origin).
        Check(
            math.hypot(*self.position_m[:2]) <= 1.3 and abs(self.position_m[2]) <= 1.3,
            f"{path}.position_m",
            self.position_m,
            "within the UR10's 1.3 m reach (|x, y| <= 1.3 m, |z| <= 1.3 m)",
        )
        Check(abs(self.yaw_rad) <= 2 * math.pi, f"{path}.yaw_rad", self.yaw_rad, "in [-2 pi, 2 pi] rad")
        sizes_ok = len(self.size_m) == 2 and all(0 < v <= 1.0 for v in self.size_m)
        Check(sizes_ok, f"{path}.size_m", self.size_m, "2 sizes in (0, 1] m")
        Check(8 <= self.hole_facets <= 128, f"{path}.hole_facets", self.hole_facets, "an integer in [8, 128]")
        Check(
            self.hydroelastic_geometry in ("mesh", "boxes"),
            f"{path}.hydroelastic_geometry",
            self.hydroelastic_geometry,
            "'mesh' or 'boxes'",
        )
        Check(all(d > 0 for d in self.hole_diameters_m), f"{path}.hole_diameters_m", self.hole_diameters_m, "drills > 0")

    def X_WB(self) -> Any:
        from pydrake.math import RigidTransform, RollPitchYaw

        return RigidTransform(RollPitchYaw(0.0, 0.0, self.yaw_rad), np.asarray(self.position_m, float))


@dataclass
class DefectModel:
    """Each pin bent independently with probability p_bend; a bent pin has its axis
    displaced by rho ~ U(0, rho_max_m) in a uniformly random horizontal direction."""

    p_bend: float = 0.125
    rho_max_m: float = 0.0003

    def Validate(self, path: str = "defects") -> None:
        CheckFinite(self, path)
        Check(0.0 <= self.p_bend <= 1.0, f"{path}.p_bend", self.p_bend, "a probability in [0, 1]")
        Check(0 <= self.rho_max_m <= 0.005, f"{path}.rho_max_m", self.rho_max_m, "in [0, 0.005] m (a bent pin, not a broken one)")

    def sample_pin_offsets_m(self, num_pins: int, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Pin-axis displacements, shape (num_pins, 2) or (size, num_pins, 2)."""
        shape = (num_pins,) if size is None else (size, num_pins)
        bent = rng.random(shape) < self.p_bend
        rho = rng.uniform(0.0, self.rho_max_m, shape) * bent
        angle = rng.uniform(0.0, 2.0 * np.pi, shape)
        if rho.size > 4096:
            return np.stack([rho * np.cos(angle), rho * np.sin(angle)], axis=-1)
        out = np.empty((*shape, 2))  # small draws (PIM's moves): the same values in fewer calls
        np.multiply(rho, np.cos(angle), out=out[..., 0])
        np.multiply(rho, np.sin(angle), out=out[..., 1])
        return out


# The yaw error of the camera class that localizes the board to sigma = 0.1 mm (the
# paper's camera): a 2-D machine-vision camera that finds each of two board fiducials to
# sigma_p = 0.1 mm, the fiducials at opposite corners of the 40 x 30 mm board (L = 50 mm
# apart), localizes the board's yaw to sigma_theta = sqrt(2) sigma_p / L = 2.8 mrad (0.16 deg).
CAMERA_CLASS_SIGMA_YAW_RAD = 0.0028


@dataclass
class PerceptionModel:
    """The perceived board position is the true one plus N(0, diag(sigma_x², sigma_y²)), in
    the board plane, and its yaw the true one plus N(0, sigma_yaw²)."""

    sigma_x_m: float = 0.0001
    sigma_y_m: float = 0.0001
    # 0: the paper's cell, whose perception error is a translation (every number in docs/
    # is for 0 unless it says otherwise). The camera class above has
    # CAMERA_CLASS_SIGMA_YAW_RAD = 0.0028 rad (docs/PARTS.md, "Yaw").
    sigma_yaw_rad: float = 0.0

    def Validate(self, path: str = "perception") -> None:
        CheckFinite(self, path)
        Check(0 <= self.sigma_x_m <= 0.01, f"{path}.sigma_x_m", self.sigma_x_m, "in [0, 0.01] m")
        Check(0 <= self.sigma_y_m <= 0.01, f"{path}.sigma_y_m", self.sigma_y_m, "in [0, 0.01] m")
        Check(0 <= self.sigma_yaw_rad <= 0.1, f"{path}.sigma_yaw_rad", self.sigma_yaw_rad, "in [0, 0.1] rad")

    def sample_yaw_error_rad(self, rng: np.random.Generator) -> float:
        """Perception yaw error (perceived minus true yaw, rad); no draw when sigma_yaw is 0,
        so the streams of every other draw are those of a scenario without yaw."""
        return float(rng.standard_normal() * self.sigma_yaw_rad) if self.sigma_yaw_rad > 0 else 0.0

    def sample_error_m(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Perception error e = p_perceived - p_true in the board plane, shape (2,) or (size, 2)."""
        shape = (2,) if size is None else (size, 2)
        return cast(np.ndarray, rng.standard_normal(shape) * np.array([self.sigma_x_m, self.sigma_y_m]))


@dataclass
class ComponentInstance:
    """One physical socket and what the camera made of the board it goes into."""

    pin_offsets_m: np.ndarray  # (num_pins, 2): bent-pin axis displacements in S
    perception_error_m: np.ndarray  # (2,): perceived minus true board position, in B
    # Perceived minus true board yaw (rad): the perceived frame is B turned by it about z_B.
    perception_yaw_error_rad: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "pin_offsets_m": np.asarray(self.pin_offsets_m).tolist(),
            "perception_error_m": np.asarray(self.perception_error_m).tolist(),
            "perception_yaw_error_rad": float(self.perception_yaw_error_rad),
        }


@dataclass
class InstanceConfig:
    """How the episode's component instance is made: sampled from the models, or given.

    Explicit values (when not empty) replace the sampled ones; this is how tests and
    experiments set up a specific bent pin or a specific perception error."""

    sample_defects: bool = True
    sample_perception_error: bool = True
    pin_offsets_m: list[list[float]] = field(default_factory=list)
    perception_error_m: list[float] = field(default_factory=list)
    # [theta]: the perception yaw error (rad, perceived minus true); []: sampled.
    perception_yaw_error_rad: list[float] = field(default_factory=list)

    def Validate(self, num_pins: int, path: str = "instance") -> None:
        CheckFinite(self, path)
        if self.pin_offsets_m:
            shape = np.asarray(self.pin_offsets_m, dtype=object).shape
            Check(shape == (num_pins, 2), f"{path}.pin_offsets_m", self.pin_offsets_m, f"{num_pins} pairs (x, y), one per pin")
            Check(
                bool(np.all(np.abs(np.asarray(self.pin_offsets_m, float)) <= 0.005)),
                f"{path}.pin_offsets_m",
                self.pin_offsets_m,
                "offsets within 0.005 m",
            )
        if self.perception_error_m:
            Check(len(self.perception_error_m) == 2, f"{path}.perception_error_m", self.perception_error_m, "2 values (x, y)")
            Check(
                all(abs(v) <= 0.01 for v in self.perception_error_m),
                f"{path}.perception_error_m",
                self.perception_error_m,
                "errors within 0.01 m",
            )
        yaw = self.perception_yaw_error_rad
        Check(
            len(yaw) <= 1 and all(abs(v) <= 0.1 for v in yaw),
            f"{path}.perception_yaw_error_rad",
            yaw,
            "[] or [theta], |theta| <= 0.1 rad",
        )


def grid_xy(rows: int, columns: int, pitch_x: float, pitch_y: float) -> np.ndarray:
    """Centred grid points (rows*columns × 2), row-major."""
    xs = (np.arange(columns) - 0.5 * (columns - 1)) * pitch_x
    ys = (np.arange(rows) - 0.5 * (rows - 1)) * pitch_y
    return np.array([[x, y] for y in ys for x in xs], dtype=float)


def pin_tolerances_m(component: ComponentSpec, board: BoardSpec) -> np.ndarray:
    """(num_pins,) each pin's radial tolerance delta_k = r_hole,k - r_pin,k."""
    return cast(np.ndarray, board.hole_radii_m(component.num_pins) - component.pin_radii_m())


def tolerance_m(component: ComponentSpec, board: BoardSpec) -> float:
    """The binding radial tolerance min_k delta_k (delta = r_hole - r_pin for the grid)."""
    return float(np.min(pin_tolerances_m(component, board)))


def UniformTolerance(delta_m: float | np.ndarray) -> float | None:
    """delta as a float when every pin has the same tolerance, else None."""
    d = np.asarray(delta_m, dtype=float).reshape(-1)
    return float(d[0]) if np.all(d == d[0]) else None


def sample_instance(
    component: ComponentSpec,
    defects: DefectModel,
    perception: PerceptionModel,
    instance: InstanceConfig,
    rng: np.random.Generator,
) -> ComponentInstance:
    """Draws (or takes from `instance`) the pin defects and the perception error."""
    n = component.num_pins
    offsets = defects.sample_pin_offsets_m(n, rng) if instance.sample_defects else np.zeros((n, 2))
    if component.pegs:
        offsets = offsets * component.bendable()[:, None]  # pegs are never bent
    error = perception.sample_error_m(rng) if instance.sample_perception_error else np.zeros(2)
    if instance.pin_offsets_m:
        offsets = np.asarray(instance.pin_offsets_m, dtype=float).reshape(n, 2)
    yaw = perception.sample_yaw_error_rad(rng) if instance.sample_perception_error else 0.0
    if instance.perception_error_m:
        error = np.asarray(instance.perception_error_m, dtype=float).reshape(2)
    if instance.perception_yaw_error_rad:
        yaw = float(instance.perception_yaw_error_rad[0])
    return ComponentInstance(pin_offsets_m=offsets, perception_error_m=error, perception_yaw_error_rad=yaw)


def rotate_xy(xy: np.ndarray, angle_rad: np.ndarray | float) -> np.ndarray:
    """Points (..., 2) turned by angle (broadcast against xy[..., 0]) about the origin."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def tip_errors_m(
    nominal_pin_xy_m: np.ndarray,
    pin_offsets_m: np.ndarray,
    board_error_m: np.ndarray,
    board_yaw_rad: float,
    xy_m: np.ndarray,
    yaw_rad: float,
) -> np.ndarray:
    """(num_pins, 2) where each pin tip lands relative to its true hole centre when the
    socket is at offset xy and turned by yaw (about S's origin) from the perceived nominal
    pose: xy + R(yaw)(p_k + d_k) - (e + R(phi) p_k), with the board error e and yaw error
    phi (true minus perceived, in the perceived board frame)."""
    p = np.asarray(nominal_pin_xy_m, float)
    pins = rotate_xy(p + np.asarray(pin_offsets_m, float), yaw_rad)
    holes = np.asarray(board_error_m, float) + rotate_xy(p, board_yaw_rad)
    return cast(np.ndarray, np.asarray(xy_m, float)[:2] + pins - holes)


def discs_intersect_batch(
    centres_m: np.ndarray, radii_m: np.ndarray, tol_m: float = 1e-12, stop_at_first: bool = False
) -> np.ndarray:
    """(n,) discs_intersect of each of n sets of discs (centres (n, K, 2), radii (K,)),
    vectorized: the centres and the pairwise circle crossings of each set are the candidate
    points, each tested against every disc of its set. stop_at_first: the sets after the
    first chunk of 64 that has an intersecting one are left False."""
    c = np.asarray(centres_m, float)
    r = np.broadcast_to(np.asarray(radii_m, float), c.shape[1:2])
    n, k = c.shape[:2]
    out = np.zeros(n, dtype=bool)
    i, j = np.triu_indices(k, 1)
    for start in range(0, n, 64):
        cc = c[start : start + 64]
        v = cc[:, j] - cc[:, i]  # (m, P, 2)
        dist = np.linalg.norm(v, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            a = (r[i] ** 2 - r[j] ** 2 + dist**2) / (2 * dist)
            h = np.sqrt(np.maximum(r[i] ** 2 - a * a, 0.0))
            unit = v / dist[..., None]
        mid = cc[:, i] + a[..., None] * unit
        normal = np.stack([-unit[..., 1], unit[..., 0]], axis=-1) * h[..., None]
        crossings = np.concatenate([mid + normal, mid - normal], axis=1)
        valid = np.concatenate([dist > 0, dist > 0], axis=1) & np.all(np.isfinite(crossings), axis=-1)
        points = np.concatenate([cc, crossings], axis=1)  # (m, K + 2P, 2)
        ok = np.concatenate([np.ones(cc.shape[:2], bool), valid], axis=1)
        inside = np.linalg.norm(points[:, :, None, :] - cc[:, None, :, :], axis=-1) <= r + tol_m
        out[start : start + 64] = np.any(ok & np.all(inside, axis=-1), axis=1)
        if stop_at_first and out[start : start + 64].any():
            break
    return out


def yaw_window_rad(nominal_pin_xy_m: np.ndarray, pin_offsets_m: np.ndarray, delta_m: float | np.ndarray) -> float:
    """A bound w on |yaw - phi| of any pose that inserts: the two pins j, k farthest apart
    (L) must both fit, so 2 L sin(|yaw - phi| / 2) <= delta_j + delta_k + |d_j - d_k|."""
    p = np.asarray(nominal_pin_xy_m, float)
    if len(p) < 2:
        return math.pi
    gaps = np.linalg.norm(p[:, None] - p[None], axis=-1)
    j, k = np.unravel_index(np.argmax(gaps), gaps.shape)
    delta = np.broadcast_to(np.asarray(delta_m, float), (len(p),))
    d = np.asarray(pin_offsets_m, float)
    slack = float(delta[j] + delta[k] + np.linalg.norm(d[j] - d[k]))
    return 2.0 * math.asin(min(1.0, slack / (2.0 * float(gaps[j, k]))))


def is_insertable_with_yaw(
    nominal_pin_xy_m: np.ndarray,
    pin_offsets_m: np.ndarray,
    board_error_m: np.ndarray,
    board_yaw_rad: float,
    delta_m: float | np.ndarray,
    resolution_m: float = 1e-7,
) -> bool:
    """Whether some offset and yaw (x, y, theta) puts every pin within its delta_k, for yaws
    within yaw_window_rad of the board's yaw error.

    One delta: the radius f(theta) of the smallest circle enclosing the tip errors at theta
    must reach delta. Each tip moves at most r_s = max |p_k + d_k| per radian, so f is
    r_s-Lipschitz: an interval of half-width h about theta with f(theta) - r_s h > delta
    holds no solution. Intervals are halved until a yaw with f <= delta is found or every
    one is excluded (or narrower than resolution_m of pin motion: then none counts).
    Per-pin deltas: the 2-D test on a grid of yaws spaced so that no pin moves more than
    20 resolution_m between two."""
    p = np.asarray(nominal_pin_xy_m, float)
    d = np.asarray(pin_offsets_m, float)
    e = np.asarray(board_error_m, float)
    w = yaw_window_rad(p, d, delta_m)
    r_s = float(np.max(np.linalg.norm(p + d, axis=1), initial=0.0))
    if r_s == 0.0:
        return is_insertable(d - e, delta_m)

    def tips(theta: float) -> np.ndarray:
        return tip_errors_m(p, d, e, board_yaw_rad, np.zeros(2), theta)

    # One delta up to round-off (a footprint's drills in mm): the smallest is used.
    deltas = np.asarray(delta_m, float).reshape(-1)
    uniform = float(np.min(deltas)) if np.ptp(deltas) <= 1e-12 else None
    if uniform is None:
        step = 20 * resolution_m / r_s
        n = 2 * int(math.ceil(w / step)) + 1
        steps = np.linspace(-w, w, n)
        yaws = board_yaw_rad + steps[np.argsort(np.abs(steps), kind="stable")]  # the likeliest first
        centres = -np.array([tips(t) for t in yaws])
        return bool(np.any(discs_intersect_batch(centres, np.asarray(delta_m, float), stop_at_first=True)))
    stack = [(board_yaw_rad, w, smallest_enclosing_radius_hull(tips(board_yaw_rad)))]
    while stack:
        theta, half, f = stack.pop()
        if f <= uniform + 1e-15:
            return True
        if f - r_s * half > uniform or r_s * half < resolution_m:
            continue
        children = [(theta + s * 0.5 * half, 0.5 * half) for s in (-1.0, 1.0)]
        scored = [(t, h, smallest_enclosing_radius_hull(tips(t))) for t, h in children]
        stack.extend(sorted(scored, key=lambda c: -c[2]))  # the smaller radius is searched first
    return False


def smallest_enclosing_radius_hull(points: np.ndarray) -> float:
    """smallest_enclosing_radius, vectorized over the circles of the convex hull's pairs
    and triples (the enclosing circle passes through hull points), for tens of points."""
    pts = np.unique(np.round(np.asarray(points, float), 15), axis=0)
    if len(pts) <= 1:
        return 0.0
    hull = pts
    if len(pts) > 3:
        from scipy.spatial import ConvexHull, QhullError

        try:
            hull = pts[ConvexHull(pts).vertices]
        except QhullError:  # collinear: the pairs of all points
            hull = pts
    i, j = np.triu_indices(len(hull), 1)
    centres = [0.5 * (hull[i] + hull[j])]
    radii = [0.5 * np.linalg.norm(hull[i] - hull[j], axis=1)]
    if len(hull) >= 3:
        a, b, c = (hull[list(t)] for t in zip(*_Triples(len(hull))))
        det = 2.0 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1]) + c[:, 0] * (a[:, 1] - b[:, 1]))
        ok = np.abs(det) > 1e-30
        a, b, c, det = a[ok], b[ok], c[ok], det[ok]
        a2, b2, c2 = (np.sum(v * v, axis=1) for v in (a, b, c))
        ux = (a2 * (b[:, 1] - c[:, 1]) + b2 * (c[:, 1] - a[:, 1]) + c2 * (a[:, 1] - b[:, 1])) / det
        uy = (a2 * (c[:, 0] - b[:, 0]) + b2 * (a[:, 0] - c[:, 0]) + c2 * (b[:, 0] - a[:, 0])) / det
        centre = np.column_stack([ux, uy])
        centres.append(centre)
        radii.append(np.linalg.norm(a - centre, axis=1))
    centre_all, radius_all = np.concatenate(centres), np.concatenate(radii)
    dist = np.linalg.norm(hull[None, :, :] - centre_all[:, None, :], axis=-1)
    covers = np.all(dist <= radius_all[:, None] * (1 + 1e-9) + 1e-15, axis=1)
    return float(np.min(radius_all[covers]))


def _Triples(n: int) -> list[tuple[int, int, int]]:
    return [(i, j, k) for i in range(n) for j in range(i + 1, n) for k in range(j + 1, n)]


def feasible_offsets(
    pin_offsets_m: np.ndarray, board_error_m: np.ndarray, xy_m: np.ndarray, delta_m: float | np.ndarray
) -> np.ndarray:
    """Whether socket offsets xy (relative to the perceived nominal pose) put every pin tip
    within its delta_k of its hole, vectorized.

    pin_offsets_m (..., num_pins, 2), board_error_m (..., 2) = true minus perceived board
    position, xy_m (..., 2) broadcast against them, delta_m a float or (num_pins,). A pin k
    lands at xy + p_k + d_k and its hole is at p_k + board_error, so the condition is
    |xy + d_k - board_error| <= delta_k.
    """
    xy = np.asarray(xy_m)[..., None, :]
    err = np.asarray(board_error_m)[..., None, :]
    dist2 = np.sum((xy + pin_offsets_m - err) ** 2, axis=-1)
    delta = np.asarray(delta_m, dtype=float)
    return cast(np.ndarray, np.all(dist2 <= delta * delta, axis=-1))


def is_insertable(pin_offsets_m: np.ndarray, delta_m: float | np.ndarray) -> bool:
    """Whether some horizontal offset puts every pin k within delta_k of its hole.

    The feasible set is the intersection of discs of radius delta_k centred at -d_k. With
    one delta it is non-empty iff the smallest enclosing circle of the points d_k has
    radius <= delta; with per-pin deltas, discs_intersect decides it."""
    uniform = UniformTolerance(delta_m)
    if uniform is not None:
        return bool(smallest_enclosing_radius(np.asarray(pin_offsets_m, float)) <= uniform + 1e-15)
    return discs_intersect(-np.asarray(pin_offsets_m, float), np.asarray(delta_m, float))


def discs_intersect(centres_m: np.ndarray, radii_m: np.ndarray, tol_m: float = 1e-12) -> bool:
    """Whether closed discs (centres (n, 2), radii (n,)) have a common point (exact up to
    tol_m). Of discs with the same centre only the smallest counts. If the intersection is
    not empty, it is a disc (whose centre is then in every disc) or a region whose
    boundary has a corner where two circles cross: so it suffices to test the centres
    and the pairwise circle crossings."""
    keys, inverse = np.unique(np.round(centres_m, 15), axis=0, return_inverse=True)
    radii = np.full(len(keys), np.inf)
    np.minimum.at(radii, inverse.reshape(-1), radii_m)
    if np.any(radii < 0):
        return False
    candidates = [keys]
    for i in range(len(keys)):
        for j in range(i + 1, len(keys)):
            v = keys[j] - keys[i]
            dist = float(np.linalg.norm(v))
            if dist > radii[i] + radii[j] + tol_m:
                return False
            if dist < abs(radii[i] - radii[j]):
                continue  # one circle inside the other: no crossing
            a = (radii[i] ** 2 - radii[j] ** 2 + dist**2) / (2 * dist)
            h = np.sqrt(max(radii[i] ** 2 - a * a, 0.0))
            mid, normal = keys[i] + a * v / dist, np.array([-v[1], v[0]]) / dist
            candidates.append(np.array([mid + h * normal, mid - h * normal]))
    points = np.vstack(candidates)
    inside = np.linalg.norm(points[:, None, :] - keys[None, :, :], axis=-1) <= radii[None, :] + tol_m
    return bool(np.any(np.all(inside, axis=1)))


def smallest_enclosing_radius(points: np.ndarray) -> float:
    """Radius of the smallest circle enclosing 2-D points (exact, brute force over the
    circles defined by pairs and triples; fine for a handful of pins)."""
    pts = np.unique(np.round(points, 15), axis=0)
    if len(pts) <= 1:
        return 0.0
    best: float | np.floating[Any] = np.inf
    candidates = []
    n = len(pts)
    for i in range(n):
        for j in range(i + 1, n):
            candidates.append((0.5 * (pts[i] + pts[j]), 0.5 * np.linalg.norm(pts[i] - pts[j])))
            for k in range(j + 1, n):
                c = _circumcentre(pts[i], pts[j], pts[k])
                if c is not None:
                    candidates.append((c, np.linalg.norm(pts[i] - c)))
    for centre, radius in candidates:
        if radius < best and np.all(np.linalg.norm(pts - centre, axis=1) <= radius * (1 + 1e-9) + 1e-15):
            best = radius
    return float(best)


def _circumcentre(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray | None:
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-30:
        return None
    a2, b2, c2 = a @ a, b @ b, c @ c
    ux = (a2 * (b[1] - c[1]) + b2 * (c[1] - a[1]) + c2 * (a[1] - b[1])) / d
    uy = (a2 * (c[0] - b[0]) + b2 * (a[0] - c[0]) + c2 * (b[0] - a[0])) / d
    return np.array([ux, uy])
