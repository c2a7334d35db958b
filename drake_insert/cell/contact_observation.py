"""What the wrist F/T sensor says about a failed insertion: which pins landed on the board
rather than in their holes, read from the centre of pressure (CoP) of the contact wrench.

Shared by the geometric task simulator (which produces the observation) and PIM (whose
posterior conditions on it), so the two use one model and one noise.

Frames (monogram notation): G is the sensor's measurement frame (the child frame of the
weld `ft_sensor_weld`, the gripper link, z pointing away from the flange, i.e. down while
inserting); S the socket frame (origin at the centre of the nominal pin tips, z up along
the pins). The grasp frame is turned by pi about x (models/tool/ft_sensor_gripper.sdf), so
R_GS = RotX(pi) and p_GS = (0, 0, L): L is the sensor-to-pin-tip lever arm, the grasp
depth plus the socket's pin length and body height.

A pin k lands at xy + p_k + d_k in the perceived board frame and its hole is at
p_k + e, so its tip is on the board iff |xy + d_k - e| > delta_k (components.feasible_offsets;
delta_k per pin for parts with mixed drills); in S it presses at p_k + d_k whatever xy is.
Of the tips on the board the lowest ones take the load (FirstContacts: a locating peg
shorter than the pins touches only when every pin is in its hole). With the force shared
by them the CoP is their force-weighted mean; the sensor's noise, divided by F_z and grown by the
lever arm for the lateral forces, and a model error calibrated against the physics cell
(tools/calibrate_contact_cop.py, docs/PIM.md) make its spread.
"""

import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from drake_insert.cell.components import ComponentSpec
from drake_insert.common.validation import Check

# Distance from the sensor frame G to the grasp frame along the tool axis (the `grasp`
# frame of models/tool/ft_sensor_gripper.sdf; tests/test_contact_observation.py checks it
# against the plant).
GRASP_DEPTH_M = 0.1


@dataclass
class ContactModelConfig:
    """The contact observation model. The default sensor is an ATI Mini45 (SI-145-5
    calibration): datasheet resolution 1/16 N on Fx, Fy, Fz and 1/752 N·m on Tx, Ty, taken
    here as the standard deviation of one sample's noise (a conservative reading of a
    resolution). A Robotiq FT 300 (the puck the cell's tool model is shaped after; its
    datasheet signal noise is 0.1 N and 0.005 N·m at 100 Hz) is the `--set` alternative."""

    sensor_name: str = "ATI Mini45 SI-145-5"
    force_noise_N: float = 1.0 / 16.0  # per sample and axis (std)
    torque_noise_Nm: float = 1.0 / 752.0  # per sample and axis (std)
    # The sensor is read at this rate (the Mini45's Net F/T box streams up to 7 kHz); an
    # observation averages window x rate readings, each with the noise above.
    sensor_rate_hz: float = 1000.0
    # The averaging window (from the alarm to the start of the lift) and its mean normal
    # force: the geometric simulator's (the closed loop passes its own); the medians of the
    # hydroelastic cell's calibration (docs/PIM.md: 26 readings of its 500 Hz simulated
    # sensor, 52 ms, at 1.82 N; the point-contact cell's: 14 readings at 250 Hz, 56 ms).
    window_s: float = 0.052
    contact_force_N: float = 1.8
    # How the touching tips share the force: in proportion to exp(g . p_k), g in 1/m (a
    # socket tilted against the board loads its lowest tips first). Fitted to the
    # hydroelastic cell's collisions (tools/fit_contact_cop.py; equal shares, g = 0, miss by
    # 2.7 mm rms along x; the point-contact cell's fit is (-864, -116)).
    load_gradient_per_m: list[float] = field(default_factory=lambda: [-368.0, -79.0])
    # CoP error of the model against the physics cell, per axis (std): where on the tip
    # face (or the hole's edge) a pin presses. Maximum likelihood on the hydroelastic cell's
    # collisions with the spread term below (single-pin contacts: 0.25 mm median).
    model_error_m: float = 0.00026
    # With several pins touching the split is uncertain: the CoP's extra spread is this
    # fraction of the force-weighted rms distance of the touching tips from their CoP
    # (maximum likelihood on the same collisions, with model_error_m).
    spread_fraction: float = 0.21
    # A wrench whose normal force is below this is not an observation (N).
    min_normal_force_N: float = 0.5
    # Probability that an accepted observation is an outlier (uniform over the footprint);
    # keeps one bad reading from ruling out the truth.
    outlier_probability: float = 0.05

    def __post_init__(self) -> None:
        self.Validate()

    def Validate(self, path: str = "contact") -> None:
        for name in ("force_noise_N", "torque_noise_Nm", "model_error_m", "spread_fraction", "min_normal_force_N"):
            value = getattr(self, name)
            Check(value >= 0, f"{path}.{name}", value, ">= 0")
        for name in ("sensor_rate_hz", "window_s", "contact_force_N"):
            value = getattr(self, name)
            Check(value > 0, f"{path}.{name}", value, "> 0")
        Check(
            len(self.load_gradient_per_m) == 2 and bool(np.all(np.isfinite(self.load_gradient_per_m))),
            f"{path}.load_gradient_per_m",
            self.load_gradient_per_m,
            "2 finite numbers (1/m)",
        )
        Check(0.0 <= self.outlier_probability < 1.0, f"{path}.outlier_probability", self.outlier_probability, "in [0, 1)")


@dataclass
class AveragedWrench:
    """What the cell measured of one collision: the tared wrench [f; tau] (6,) in G (N,
    N·m), averaged over `samples` readings during `duration_s` (from the alarm to the
    start of the lift; nan: unknown, the readings are the samples)."""

    wrench_G: np.ndarray
    samples: int
    duration_s: float = math.nan

    def readings(self, config: "ContactModelConfig") -> int:
        """How many of the modelled sensor's readings the window holds (at least `samples`)."""
        at_rate = self.duration_s * config.sensor_rate_hz if math.isfinite(self.duration_s) else 0.0
        return max(int(self.samples), round(at_rate), 1)


@dataclass
class ContactObservation:
    """An accepted observation: the CoP (2,) in S and the normal force it was read at."""

    cop_xy_m: np.ndarray
    normal_force_N: float
    samples: int  # sensor readings averaged (sets the noise)


def lever_arm_m(pin_length_m: float, body_height_m: float) -> float:
    """L: sensor frame to the pin-tip plane along the tool axis (m)."""
    return GRASP_DEPTH_M + pin_length_m + body_height_m


def ComponentLeverArm_m(component: ComponentSpec) -> float:
    """L of a component: to the tip plane of its longest pins (S), under the body."""
    return lever_arm_m(component.max_pin_length_m, component.body_size_m[2])


def TipHeights_m(component: ComponentSpec) -> np.ndarray:
    """(num_pins,) how far each pin's (or peg's) tip sits above S's tip plane: L_max - L_k."""
    return cast(np.ndarray, component.max_pin_length_m - component.pin_lengths_m())


# Tips within this height of the lowest touching one bear the load together (m).
_SAME_HEIGHT_M = 1e-6


def FirstContacts(touching: np.ndarray, tip_height_m: np.ndarray | None) -> np.ndarray:
    """(..., K) the touching tips that bear the load: those at the lowest height among the
    touching ones (tip_height_m (K,), None: all at one height). The descent stops at the
    first contact, so a higher tip (a shorter peg) is pressed only when no lower tip is."""
    if tip_height_m is None or not np.any(tip_height_m):
        return touching
    h = np.where(touching, np.asarray(tip_height_m, float), np.inf)
    lowest = np.min(h, axis=-1, keepdims=True)
    first: np.ndarray = touching & (h <= lowest + _SAME_HEIGHT_M)
    return first


def R_GS() -> np.ndarray:
    """RotX(pi): x_S = x_G, y_S = -y_G, z_S = -z_G."""
    return np.diag([1.0, -1.0, -1.0])


def WrenchAtSensor(points_S_m: np.ndarray, forces_S_N: np.ndarray, lever_arm: float) -> np.ndarray:
    """[f; tau] (6,) in G about G's origin of point forces forces_S (M, 3) applied at
    points (M, 2) of the tip plane z_S = 0, expressed in S."""
    R = R_GS()
    p_GS = np.array([0.0, 0.0, lever_arm])
    points_G = p_GS + np.column_stack([points_S_m, np.zeros(len(points_S_m))]) @ R.T
    forces_G = np.asarray(forces_S_N, float) @ R.T
    return np.concatenate([forces_G.sum(axis=0), np.cross(points_G, forces_G).sum(axis=0)])


def CentreOfPressure(wrench_G: np.ndarray, lever_arm: float) -> tuple[np.ndarray, float]:
    """The CoP (2,) in the tip plane of S and the normal force f_Sz (N) of a wrench [f; tau]
    in G: the moment is moved from G to S's origin (tau_S = tau_G - p_GS x f, which is
    where the lateral forces' lever arm enters), and a force f_S at (x, y, 0) makes
    tau_S = (y f_z, -x f_z, .) up to the lateral terms' z moment. nan where f_Sz is 0."""
    w = np.asarray(wrench_G, float)
    f_G, tau_G = w[:3], w[3:6]
    p_GS = np.array([0.0, 0.0, lever_arm])
    R = R_GS()
    f_S = R.T @ f_G
    tau_S = R.T @ (tau_G - np.cross(p_GS, f_G))
    fz = f_S[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.array([-tau_S[1] / fz, tau_S[0] / fz]) if fz != 0 else np.full(2, np.nan)
    return cop, float(fz)


def CopNoiseStd_m(config: ContactModelConfig, normal_force_N: float, samples: int, lever_arm: float) -> float:
    """Std of the CoP's sensor noise per axis for an average of `samples` readings: the
    torque noise and the lateral force noise times L, over F_z."""
    per_sample = math.hypot(config.torque_noise_Nm, lever_arm * config.force_noise_N)
    return per_sample / (math.sqrt(max(1, samples)) * max(abs(normal_force_N), 1e-12))


def AcceptObservation(
    config: ContactModelConfig,
    wrench_G: np.ndarray | None,
    samples: int,
    lever_arm: float,
    nominal_pin_xy_m: np.ndarray,
    rho_max_m: float,
) -> tuple[ContactObservation | None, str]:
    """The observation of an averaged wrench, or None and why it is rejected: a missing or
    non-finite wrench, a normal force below min_normal_force_N (or pulling), or a CoP that
    no contact of the pins can make (outside the pin grid's box grown by rho_max and five
    standard deviations of its noise). A rejected wrench leaves the failure as pass/fail."""
    if wrench_G is None:
        return None, "no wrench"
    w = np.asarray(wrench_G, float).reshape(-1)
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        return None, "wrench is not 6 finite numbers"
    cop, fz = CentreOfPressure(w, lever_arm)
    if not fz >= config.min_normal_force_N:
        return None, f"normal force {fz:.3g} N below {config.min_normal_force_N} N"
    margin = rho_max_m + 5.0 * math.hypot(CopNoiseStd_m(config, fz, samples, lever_arm), config.model_error_m)
    lo, hi = nominal_pin_xy_m.min(axis=0) - margin, nominal_pin_xy_m.max(axis=0) + margin
    if not (np.all(np.isfinite(cop)) and np.all(cop >= lo) and np.all(cop <= hi)):
        return None, f"centre of pressure {np.round(cop * 1e3, 3).tolist()} mm is outside the pins' reach"
    return ContactObservation(cop, fz, int(samples)), ""


def TouchingPins(tip_offsets_m: np.ndarray, xy_m: np.ndarray, delta_m: float | np.ndarray) -> np.ndarray:
    """(..., K) whether each pin's tip lands on the board at offset xy (2,), for tip offsets
    c = d - e (..., K, 2): |xy + c_k| > delta (the complement of feasibility, pin by pin)."""
    dx = np.asarray(xy_m)[..., None, :] + tip_offsets_m if np.ndim(xy_m) > 1 else xy_m + tip_offsets_m
    touching: np.ndarray = np.sum(dx * dx, axis=-1) > delta_m * delta_m
    return touching


def LoadWeights(config: ContactModelConfig, pin_xy_S_m: np.ndarray, touching: np.ndarray) -> np.ndarray:
    """(..., K) each touching tip's share of the normal force, exp(g . p_k) normalized over
    the touching tips (g = load_gradient_per_m): a socket slightly tilted against the board
    loads its lowest tips first. 0 for the others; all 0 where none touches."""
    g = np.asarray(config.load_gradient_per_m, float)
    s = pin_xy_S_m @ g
    s = np.where(touching, s, -np.inf)
    top = s[..., 0].copy()  # the max over the pins (exact in any order; a loop beats a reduction over K)
    for k in range(1, s.shape[-1]):
        np.maximum(top, s[..., k], out=top)
    top = top[..., None]
    with np.errstate(invalid="ignore"):
        w = np.exp(s - np.where(np.isfinite(top), top, 0.0))  # exp(-inf) = 0 where a tip does not touch
        shares: np.ndarray = w / np.sum(w, axis=-1, keepdims=True)
        return shares


def PredictedCop(
    pin_xy_S_m: np.ndarray, touching: np.ndarray, config: ContactModelConfig | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The CoP (..., 2) of the touching tips (pin_xy_S = p_k + d_k, (..., K, 2); touching
    (..., K)) with the model's load weights (equal ones without a config), and the
    force-weighted rms distance (...) of those tips from it (nan CoP where none touches)."""
    if config is None:
        w = touching / np.maximum(np.sum(touching, axis=-1, keepdims=True), 1)
        w = np.where(np.any(touching, axis=-1, keepdims=True), w, np.nan)
    else:
        w = LoadWeights(config, pin_xy_S_m, touching)
    mean = np.einsum("...k,...kj->...j", w, pin_xy_S_m)
    gap_x, gap_y = pin_xy_S_m[..., 0] - mean[..., 0, None], pin_xy_S_m[..., 1] - mean[..., 1, None]
    spread2 = np.einsum("...k,...k->...", w, gap_x * gap_x + gap_y * gap_y)  # the sum over the 2 axes, per axis
    return mean, np.sqrt(np.maximum(spread2, 0.0))


def CopLogLikelihood(
    config: ContactModelConfig,
    observation: ContactObservation,
    predicted_cop_m: np.ndarray,
    spread_m: np.ndarray,
    lever_arm: float,
    footprint_area_m2: float,
) -> np.ndarray:
    """log p(observed CoP | predicted CoP, spread) (...): an isotropic Gaussian whose
    variance is the sensor noise², the model error² and (spread_fraction · spread)², mixed
    with outlier_probability of a uniform density over the footprint. A hypothesis in
    which no pin touches (nan prediction) gets -inf: the attempt would have succeeded."""
    noise = CopNoiseStd_m(config, observation.normal_force_N, observation.samples, lever_arm)
    return CopLogDensity(
        observation.cop_xy_m, np.asarray(noise**2 + config.model_error_m**2), predicted_cop_m, spread_m, config, footprint_area_m2
    )


def CopLogDensity(
    cop_xy_m: np.ndarray,
    base_var_m2: np.ndarray,
    predicted_cop_m: np.ndarray,
    spread_m: np.ndarray,
    config: ContactModelConfig,
    footprint_area_m2: float,
) -> np.ndarray:
    """CopLogLikelihood on arrays that broadcast: observed CoPs (..., 2), their noise² +
    model error² (...), predictions (..., 2) and spreads (...)."""
    var = np.maximum(base_var_m2 + (config.spread_fraction * spread_m) ** 2, 1e-16)
    gap_x, gap_y = cop_xy_m[..., 0] - predicted_cop_m[..., 0], cop_xy_m[..., 1] - predicted_cop_m[..., 1]
    d2 = gap_x * gap_x + gap_y * gap_y  # the sum of squares over the 2 axes, per axis
    eps = config.outlier_probability
    log_out = math.log(eps / footprint_area_m2) if eps > 0 else -np.inf
    with np.errstate(invalid="ignore"):
        log_gauss = -0.5 * d2 / var - np.log(2.0 * np.pi * var)
        out = np.logaddexp(math.log1p(-eps) + log_gauss, log_out)
    return np.where(np.isnan(d2), -np.inf, out)


def WindowReadings(config: ContactModelConfig) -> int:
    """The geometric simulator's readings per observation: window x sensor rate."""
    return max(1, round(config.window_s * config.sensor_rate_hz))


def SimulateWrench(
    config: ContactModelConfig,
    nominal_pin_xy_m: np.ndarray,
    pin_offsets_m: np.ndarray,
    board_error_m: np.ndarray,
    xy_m: np.ndarray,
    delta_m: float | np.ndarray,
    lever_arm: float,
    rng: np.random.Generator,
    tip_height_m: np.ndarray | None = None,
) -> np.ndarray | None:
    """The geometric task simulator's averaged tared wrench (6,) in G for an attempt at xy:
    contact_force_N shared by the first tips that land on the board (FirstContacts, the
    model's load weights), at their tips p_k + d_k, no lateral force, plus the sensor's
    noise averaged over window_s x sensor_rate_hz readings. None when no pin touches (the
    attempt inserts)."""
    touching = TouchingPins(pin_offsets_m - board_error_m, np.asarray(xy_m, float), delta_m)
    if not touching.any():
        return None
    touching = FirstContacts(touching, tip_height_m)
    tips = nominal_pin_xy_m + pin_offsets_m
    points = tips[touching]
    forces = np.zeros((len(points), 3))
    forces[:, 2] = config.contact_force_N * LoadWeights(config, tips, touching)[touching]
    wrench = WrenchAtSensor(points, forces, lever_arm)
    scale = 1.0 / math.sqrt(WindowReadings(config))
    noise = rng.standard_normal(6) * np.repeat([config.force_noise_N, config.torque_noise_Nm], 3) * scale
    noisy: np.ndarray = wrench + noise
    return noisy
