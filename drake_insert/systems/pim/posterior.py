"""Probabilistic Inference Module (paper Sec. IV-C, eq. 4): where to try the next insertion.

Pure numpy core; a Drake LeafSystem wraps these policies elsewhere.

All poses are horizontal socket offsets x (2,) in the board plane, in metres, relative to
the PERCEIVED nominal pose. A task is the unknown pair (board error e = true minus
perceived board position, pin-axis offsets d_k); an attempt at x succeeds iff
|x + d_k - e| <= delta for every pin k (components.feasible_offsets). Samples of a task
are stored as (e, d) together with the tip offsets c_k = d_k - e, because feasibility
depends on c only: x is feasible iff |x + c_k| <= delta for all k.

PIM estimates P(x) = P(x feasible | every failed pose infeasible) with samples from the
prior (e ~ N(0, diag(sigma_x², sigma_y²)), d ~ DefectModel) that are consistent with the
history, and maximizes it with CMA-ES. Baselines: a Gaussian random policy, an
Archimedean spiral, and a dense-grid maximizer of the same posterior (the reference).

Yaw (sigma_yaw_rad > 0): the board may also be turned, by phi ~ N(0, sigma_yaw²) about its
perceived frame, so that its true holes are at e + R(phi) p_k, and the poses are
(x, y, theta): pin k's tip lands at (x, y) + R(theta)(p_k + d_k). A sample's board error is
then (e_x, e_y, phi), and its "tip offsets" are the pins in S and the true holes,
(p_k + d_k, e + R(phi) p_k) packed as (N, num_pins, 4); every pin is kept (turning moves
straight pins differently). With sigma_yaw_rad = 0 nothing of this runs: the arrays, the
random streams and the arithmetic are those of the translation-only PIM.
"""

import math
from dataclasses import dataclass, field
from typing import Any, Self, cast

import numpy as np

from drake_insert.cell.components import (
    BoardSpec,
    ComponentSpec,
    DefectModel,
    UniformTolerance,
    pin_tolerances_m,
    rotate_xy,
)
from drake_insert.systems.pim.config import PimConfig


@dataclass
class ToleranceModel:
    """PIM's generative model of one task: board error e ~ N(0, diag(sigma²)) (the true
    nominal pose about the perceived one), or with dof > 0 a bivariate Student t of dof
    degrees of freedom and scale sigma (heavy tails: a camera worse than sigma), and pin
    offsets d ~ DefectModel. delta_m is one tolerance, or (num_pins,) per-pin tolerances
    delta_k; bendable (num_pins,) marks the pins the defect model bends (None: all)."""

    delta_m: float | np.ndarray
    sigma_xy_m: np.ndarray  # (2,)
    defects: DefectModel
    num_pins: int
    bendable: np.ndarray | None = None
    dof: float = 0.0  # 0: Gaussian board error; > 0: Student t with these degrees of freedom
    # The board's yaw error std (rad); > 0: poses and board errors are (x, y, theta).
    sigma_yaw_rad: float = 0.0
    nominal_pin_xy_m: np.ndarray | None = None  # (num_pins, 2) p_k, needed with yaw

    @property
    def yaw(self) -> bool:
        """Whether the model has a yaw error (poses and board errors of 3 values)."""
        return self.sigma_yaw_rad > 0

    @property
    def pose_dim(self) -> int:
        return 3 if self.yaw else 2

    @property
    def sigma_pose(self) -> np.ndarray:
        """(pose_dim,) the prior std of the board error: sigma_x, sigma_y[, sigma_yaw]."""
        sigma = np.asarray(self.sigma_xy_m, float)
        return np.append(sigma, self.sigma_yaw_rad) if self.yaw else sigma

    @property
    def exchangeable(self) -> bool:
        """Whether the pins are interchangeable (one delta, all bendable, no yaw), so that a
        sample's pins can be reordered and its straight pins merged."""
        uniform = UniformTolerance(self.delta_m) is not None
        return uniform and not self.yaw and (self.bendable is None or bool(np.all(self.bendable)))

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n prior samples: board errors e (n, 2), or (e, phi) (n, 3) with yaw, and pin
        offsets d (n, num_pins, 2). The yaw is drawn last, so the other draws are the same."""
        board_error_m = self.sample_board_error(n, rng)
        d = self.defects.sample_pin_offsets_m(self.num_pins, rng, size=n)
        if self.yaw:
            board_error_m = np.column_stack([board_error_m, rng.standard_normal(n) * self.sigma_yaw_rad])
        return board_error_m, d if self.bendable is None else d * self.bendable[:, None]

    def sample_board_error(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n board errors (n, 2) from the prior: Gaussian, or a Gaussian over sqrt(chi²_dof / dof)."""
        board_error_m: np.ndarray = rng.standard_normal((n, 2)) * self.sigma_xy_m
        if self.dof > 0:
            board_error_m /= np.sqrt(rng.chisquare(self.dof, n) / self.dof)[:, None]
        return board_error_m

    def tip_offsets(self, board_error_m: np.ndarray, pin_offsets_m: np.ndarray) -> np.ndarray:
        """What feasibility needs of samples (e, d): c = d - e (n, K, 2) (tip_offsets), or
        with yaw the pins p_k + d_k and the true holes e + R(phi) p_k as (n, K, 4), float32."""
        if not self.yaw:
            return tip_offsets(board_error_m, pin_offsets_m)
        assert self.nominal_pin_xy_m is not None, "a yaw model needs the pin positions"
        p = self.nominal_pin_xy_m[: pin_offsets_m.shape[1]]
        phi = board_error_m[:, 2:3]
        holes = board_error_m[:, None, :2] + rotate_xy(p[None], phi)
        return np.concatenate([p + pin_offsets_m, holes], axis=-1).astype(np.float32)

    def delta2_per_pin(self, num_pins: int, dtype: np.dtype[np.floating[Any]]) -> np.ndarray:
        """(num_pins,) delta_k² of the first num_pins pins, in dtype."""
        uniform = UniformTolerance(self.delta_m)
        if uniform is not None:
            return np.full(num_pins, uniform * uniform, dtype=dtype)
        return (np.asarray(self.delta_m, float) ** 2).astype(dtype)[:num_pins]

    def board_error_log_density(self, board_error_m: np.ndarray) -> np.ndarray:
        """Unnormalized log prior density of board errors (n, 2) (or (n, 3) with yaw): the
        translation Gaussian or Student t, the yaw Gaussian; axes with sigma 0 are held at 0
        by every move, so they are left out."""
        sigma = self.sigma_pose
        scale = np.where(sigma > 0, sigma, 1.0)
        z2 = (board_error_m / scale) ** 2
        q = np.sum(z2[..., :2], axis=-1)
        log_density = -0.5 * (self.dof + 2.0) * np.log1p(q / self.dof) if self.dof > 0 else -0.5 * q
        if self.yaw:
            log_density = log_density - 0.5 * z2[..., 2]
        return cast(np.ndarray, log_density)

    def feasible(self, xy_m: np.ndarray, tip_offsets_m: np.ndarray) -> np.ndarray:
        """(M, N): whether each pose xy (M, 2) succeeds for each sample with tip offsets c
        (N, num_pins, 2). This is components.feasible_offsets with the board error folded
        into c, evaluated pin by pin on contiguous (M, N) arrays: numpy reductions over the
        short pin and xy axes are several times slower. Every probability and consistency
        test goes through here, so they agree to the last bit. Computed in the dtype of c.
        With yaw: poses (M, 3) and the packed (N, num_pins, 4) of tip_offsets (_feasible_yaw)."""
        if tip_offsets_m.shape[-1] == 4:
            return self._feasible_yaw(xy_m, tip_offsets_m)
        dtype = tip_offsets_m.dtype
        xy = np.asarray(xy_m, dtype=dtype)
        x, y = xy[:, 0:1], xy[:, 1:2]
        cx, cy = np.ascontiguousarray(tip_offsets_m[..., 0].T), np.ascontiguousarray(tip_offsets_m[..., 1].T)
        ok = np.ones((len(x), tip_offsets_m.shape[0]), dtype=bool)
        dx, dy, inside = np.empty(ok.shape, dtype), np.empty(ok.shape, dtype), np.empty(ok.shape, dtype=bool)
        delta2 = self.delta2_per_pin(tip_offsets_m.shape[1], dtype)
        for k in range(tip_offsets_m.shape[1]):
            np.add(x, cx[k], out=dx)
            np.add(y, cy[k], out=dy)
            np.multiply(dx, dx, out=dx)
            np.multiply(dy, dy, out=dy)
            np.add(dx, dy, out=dx)
            ok &= np.less_equal(dx, delta2[k], out=inside)
        return ok

    def _feasible_yaw(self, pose: np.ndarray, packed: np.ndarray) -> np.ndarray:
        """feasible with yaw: pin k's tip at (x, y) + R(theta) s_k against its hole h_k, for
        poses (M, 3) (a 2-column pose has theta 0) and packed (s_k, h_k) (N, K, 4)."""
        dtype = packed.dtype
        pose = np.asarray(pose, float).reshape(len(pose), -1)
        theta = pose[:, 2:3] if pose.shape[1] > 2 else np.zeros((len(pose), 1))
        x, y = pose[:, 0:1].astype(dtype), pose[:, 1:2].astype(dtype)
        c, s = np.cos(theta).astype(dtype), np.sin(theta).astype(dtype)
        ok = np.ones((len(pose), packed.shape[0]), dtype=bool)
        delta2 = self.delta2_per_pin(packed.shape[1], dtype)
        for k in range(packed.shape[1]):
            sx, sy, hx, hy = (np.ascontiguousarray(packed[:, k, i]) for i in range(4))
            dx = x + (c * sx - s * sy) - hx
            dy = y + (s * sx + c * sy) - hy
            ok &= dx * dx + dy * dy <= delta2[k]
        return ok

    def consistent(self, tip_offsets_m: np.ndarray, failed_xy_m: np.ndarray) -> np.ndarray:
        """(N,) whether each sample (N, num_pins, 2) makes every failed pose (F, 2) infeasible."""
        return cast(np.ndarray, ~np.any(self.feasible(failed_xy_m, tip_offsets_m), axis=0))


def tip_offsets(board_error_m: np.ndarray, pin_offsets_m: np.ndarray) -> np.ndarray:
    """c = d - e (n, num_pins, 2): where each pin tip sits relative to its true hole when
    the socket is at the perceived nominal pose. In float32 (resolution ~1e-11 m at these
    sizes), which makes the feasibility tests about twice as fast as in float64."""
    return cast(np.ndarray, (pin_offsets_m - board_error_m[:, None, :]).astype(np.float32))


@dataclass
class TolerancePosterior:
    """The task posterior given the failed poses, as num_samples history-consistent samples.

    After each failure the samples for which the failed pose was feasible are dropped, and
    the set is refilled: first by rejection from the prior (exact, in vectorized batches,
    within a budget), then by resample-move: duplicates of surviving samples moved by a
    few Metropolis-Hastings sweeps whose target is prior × 1[consistent with the history],
    so the estimate does not collapse onto a few samples as failures accumulate. If no
    sample explains the history, `exhausted` is set and every probability is 0."""

    model: ToleranceModel
    num_samples: int
    rejection_budget_per_sample: float
    num_move_sweeps: int
    move_step_m: np.ndarray  # (2,) (or (3,) with yaw) random-walk std of the board-error move
    board_error_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (N, 2) e, or (N, 3) (e, phi)
    # (N, num_pins, 2) d, each row's bent pins first (pins are exchangeable).
    pin_offsets_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    # (N, K, 2) c = d - e over the first K pins, K = 1 + the most bent pins of any sample:
    # the other pins are straight, so their c is bitwise that of an included straight pin.
    tip_offsets_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    failed_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (F, 2)
    exhausted: bool = False

    @classmethod
    def FromConfig(cls, config: PimConfig, component: ComponentSpec, board: BoardSpec, defects: DefectModel) -> Self:
        delta = pin_tolerances_m(component, board)
        uniform = UniformTolerance(delta)
        bendable = component.bendable() if component.pegs else None
        model = ToleranceModel(
            delta if uniform is None else uniform,
            config.sigma_xy_m,
            defects,
            component.num_pins,
            bendable,
            dof=config.board_error_dof,
            sigma_yaw_rad=config.sigma_yaw_rad,
            nominal_pin_xy_m=component.nominal_pin_xy_m() if config.sigma_yaw_rad > 0 else None,
        )
        return cls(
            model=model,
            num_samples=int(config.num_samples),
            rejection_budget_per_sample=config.rejection_budget_per_sample,
            num_move_sweeps=int(config.num_move_sweeps),
            move_step_m=config.move_step_per_sigma * model.sigma_pose,
        )

    def reset(self, rng: np.random.Generator) -> None:
        """Forgets the history and draws num_samples from the prior."""
        self._set_samples(*self.model.sample(self.num_samples, rng))
        self.failed_xy_m = np.zeros((0, self.model.pose_dim))
        self.exhausted = False

    def poses(self, xy_m: np.ndarray) -> np.ndarray:
        """Poses (F, pose_dim) from offsets (F, 2) or poses (F, 3): a missing yaw is 0; a
        translation-only model reads the offsets."""
        xy = np.asarray(xy_m, float)
        xy = xy.reshape(1, -1) if xy.ndim == 1 else xy.reshape(-1, xy.shape[-1])
        dim = self.model.pose_dim
        if xy.shape[1] == dim:
            return xy
        return xy[:, :dim] if xy.shape[1] > dim else np.column_stack([xy, np.zeros((len(xy), dim - xy.shape[1]))])

    def condition(self, failed_xy_m: np.ndarray, rng: np.random.Generator) -> None:
        """Adds failed poses (F, 2) (or (F, 3) with yaw) to the history, drops the samples
        they contradict and refills the set to num_samples."""
        failed_xy_m = self.poses(failed_xy_m)
        self.failed_xy_m = np.vstack([self.failed_xy_m, failed_xy_m])
        keep = self.model.consistent(self.tip_offsets_m, failed_xy_m)
        e, d = self.board_error_m[keep], self.pin_offsets_m[keep]
        e, d = self._refill_by_rejection(e, d, rng)
        e, d = self._refill_by_moves(e, d, rng)
        self._set_samples(e, d)
        self.exhausted = len(e) == 0

    def success_probability(self, xy_m: np.ndarray) -> np.ndarray:
        """Estimated P(success) at poses (..., 2) (or (..., 3) with yaw): the fraction of
        history-consistent samples for which the pose is feasible (exactly 0 at every
        failed pose)."""
        xy = np.asarray(xy_m, float)
        flat = xy.reshape(-1, xy.shape[-1])
        if self.exhausted or len(flat) == 0:
            return np.zeros(xy.shape[:-1])
        chunk = max(1, 2**20 // max(1, len(self.board_error_m)))  # keeps (M, N) temporaries ~8 MB
        p = np.concatenate(
            [np.mean(self.model.feasible(flat[i : i + chunk], self.tip_offsets_m), axis=1) for i in range(0, len(flat), chunk)]
        )
        return p.reshape(xy.shape[:-1])

    def feasible_region_centres_m(self, index: np.ndarray) -> np.ndarray:
        """(len(index), 2) a central pose of the feasible set of samples `index`: the
        bounding-box centre of their hole discs (centres -c_k); e itself without bent pins.
        With yaw (len(index), 3): the same at theta = phi, the sample's board yaw."""
        if self.model.yaw:
            packed = self.tip_offsets_m[index].astype(float)
            phi = self.board_error_m[index, 2]
            centres = packed[..., 2:] - rotate_xy(packed[..., :2], phi[:, None])
            xy = 0.5 * (centres.min(axis=1) + centres.max(axis=1))
            return np.column_stack([xy, phi])
        centres = -self.tip_offsets_m[index].astype(float)
        return cast(np.ndarray, 0.5 * (centres.min(axis=1) + centres.max(axis=1)))

    def grid_success_probability(self, origin_m: np.ndarray, spacing_m: float, shape: tuple[int, int]) -> np.ndarray:
        """P(success) at every point origin + (i, j) * spacing of a grid of `shape`.

        A sample can only be feasible inside the disc of radius delta about its first hole
        centre -c_0, so only the square patch of grid points around it is tested, pin by pin
        on the separable squared distances (dx² (n, P) + dy² (n, P) -> (n, P, P)); the
        feasible points are counted with bincount. Same arithmetic as `feasible`."""
        counts = np.zeros(shape[0] * shape[1])
        n = len(self.board_error_m)
        if self.exhausted or n == 0:
            return counts.reshape(shape)
        chunk = self._grid_chunk(spacing_m)
        for start in range(0, n, chunk):
            counts += self._grid_counts(self.tip_offsets_m[start : start + chunk], origin_m, spacing_m, shape)
        return (counts / n).reshape(shape)

    def grid_success_probability_yaw(
        self, origin_m: np.ndarray, spacing_m: float, shape: tuple[int, int], yaw_rad: np.ndarray
    ) -> np.ndarray:
        """With yaw: P(success) (len(yaw_rad), *shape) at the poses (origin + (i, j) *
        spacing, yaw_rad[l]). At a fixed theta a sample's tip offsets are
        c_k(theta) = R(theta) s_k - h_k (pose (x, y, theta) puts tip k at (x, y) + c_k), so
        each theta is the 2-D grid of those. A sample is tested only at the thetas within
        its yaw window (yaw_windows_rad): at the others no pose fits it."""
        yaw_rad = np.asarray(yaw_rad, float).reshape(-1)
        counts = np.zeros((len(yaw_rad), shape[0] * shape[1]))
        n = len(self.board_error_m)
        if self.exhausted or n == 0:
            return counts.reshape(len(yaw_rad), *shape)
        packed = self.tip_offsets_m
        pins, holes = packed[..., :2].astype(float), packed[..., 2:].astype(float)
        phi, window = self.board_error_m[:, 2], self.yaw_windows_rad()
        chunk = self._grid_chunk(spacing_m)
        for i, theta in enumerate(yaw_rad):
            near = np.flatnonzero(np.abs(theta - phi) <= window)
            for start in range(0, len(near), chunk):
                rows = near[start : start + chunk]
                tips = (rotate_xy(pins[rows], theta) - holes[rows]).astype(packed.dtype)
                counts[i] += self._grid_counts(tips, origin_m, spacing_m, shape)
        return (counts / n).reshape(len(yaw_rad), *shape)

    def yaw_windows_rad(self) -> np.ndarray:
        """(N,) with yaw: a bound w_i on |theta - phi_i| of any pose that fits sample i. The
        two nominal pins j, k farthest apart (L) must both fit, so
        2 L sin(|theta - phi| / 2) <= delta_j + delta_k + |d_j - d_k| (plus 1e-6 rad for
        the float32 samples)."""
        p = np.asarray(self.model.nominal_pin_xy_m, float)
        gap = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
        j, k = np.unravel_index(int(np.argmax(gap)), gap.shape)
        length = float(gap[j, k])
        if length == 0.0:
            return np.full(len(self.board_error_m), math.pi)
        delta = np.sqrt(self.model.delta2_per_pin(len(p), np.dtype(np.float64)))
        d = self.pin_offsets_m
        slack = delta[j] + delta[k] + np.linalg.norm(d[:, j] - d[:, k], axis=-1)
        return cast(np.ndarray, 2.0 * np.arcsin(np.minimum(1.0, slack / (2.0 * length))) + 1e-6)

    def _grid_chunk(self, spacing_m: float) -> int:
        """Samples per patch batch: keeps the (n, P, P) temporaries ~1 M elements."""
        r = int(math.ceil(float(np.max(self.model.delta_m)) / spacing_m + 0.5))
        return max(1, 2**20 // (2 * r + 1) ** 2)

    def _grid_counts(self, tips: np.ndarray, origin_m: np.ndarray, spacing_m: float, shape: tuple[int, int]) -> np.ndarray:
        """(shape[0] * shape[1],) how many of the samples with tip offsets `tips` (n, K, 2)
        each grid point fits (grid_success_probability's patch test)."""
        r = int(math.ceil(float(np.max(self.model.delta_m)) / spacing_m + 0.5))
        steps = np.arange(-r, r + 1)
        centre = np.rint((-tips[:, 0] - origin_m) / spacing_m).astype(int)  # (n, 2) grid index
        # (n, P) grid x and y of the patch, computed like the poses the policy returns.
        gx = (origin_m[0] + (centre[:, 0:1] + steps) * spacing_m).astype(tips.dtype)
        gy = (origin_m[1] + (centre[:, 1:2] + steps) * spacing_m).astype(tips.dtype)
        delta2 = self.model.delta2_per_pin(tips.shape[1], tips.dtype)
        ok = np.ones((len(tips), len(steps), len(steps)), dtype=bool)
        for k in range(tips.shape[1]):
            dx, dy = gx + tips[:, k, 0:1], gy + tips[:, k, 1:2]
            ok &= (dx * dx)[:, :, None] + (dy * dy)[:, None, :] <= delta2[k]
        s, a, b = np.nonzero(ok)
        ix, iy = centre[s, 0] + steps[a], centre[s, 1] + steps[b]
        inside = (ix >= 0) & (ix < shape[0]) & (iy >= 0) & (iy < shape[1])
        return np.bincount(ix[inside] * shape[1] + iy[inside], minlength=shape[0] * shape[1]).astype(float)

    def _set_samples(self, board_error_m: np.ndarray, pin_offsets_m: np.ndarray) -> None:
        if not self.model.exchangeable:  # pins with their own delta (or turned) keep their order, all of them
            self.board_error_m, self.pin_offsets_m = board_error_m, pin_offsets_m
            self.tip_offsets_m = self.model.tip_offsets(board_error_m, pin_offsets_m)
            return
        bent = (pin_offsets_m[..., 0] != 0.0) | (pin_offsets_m[..., 1] != 0.0)
        order = np.argsort(~bent, axis=1)  # bent pins first
        self.board_error_m = board_error_m
        self.pin_offsets_m = pin_offsets_m[np.arange(len(order))[:, None], order]
        num_pins = min(self.model.num_pins, int(bent.sum(axis=1).max(initial=0)) + 1)
        self.tip_offsets_m = tip_offsets(board_error_m, self.pin_offsets_m[:, :num_pins])

    def _refill_by_rejection(self, e: np.ndarray, d: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Appends prior draws consistent with the history, at most the budget of draws, in
        batches of four times the shortfall (most draws are accepted after a few failures)."""
        budget = int(self.rejection_budget_per_sample * self.num_samples)
        while len(e) < self.num_samples and budget > 0:
            batch = min(budget, max(64, 4 * (self.num_samples - len(e))))
            e_new, d_new = self.model.sample(batch, rng)
            budget -= len(e_new)
            ok = np.flatnonzero(self.model.consistent(self.model.tip_offsets(e_new, d_new), self.failed_xy_m))
            ok = ok[: self.num_samples - len(e)]
            e, d = np.concatenate([e, e_new[ok]]), np.concatenate([d, d_new[ok]])
        return e, d

    def _refill_by_moves(self, e: np.ndarray, d: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Appends duplicates of random samples, each moved by num_move_sweeps sweeps."""
        deficit = self.num_samples - len(e)
        if deficit <= 0 or len(e) == 0:
            return e, d
        pick = rng.integers(len(e), size=deficit)
        e_moved, d_moved = e[pick], d[pick]
        for _ in range(self.num_move_sweeps):
            e_moved = self._move_board_error(e_moved, d_moved, rng)
            d_moved = self._move_one_pin(e_moved, d_moved, rng)
        return np.concatenate([e, e_moved]), np.concatenate([d, d_moved])

    def _move_board_error(self, e: np.ndarray, d: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Random-walk Metropolis on e with d held fixed."""
        e_new = e + rng.standard_normal(e.shape) * self.move_step_m
        log_ratio = self.model.board_error_log_density(e_new) - self.model.board_error_log_density(e)
        accept = np.log(rng.random(len(e))) < log_ratio
        accept &= self.model.consistent(self.model.tip_offsets(e_new, d), self.failed_xy_m)
        return np.where(accept[:, None], e_new, e)

    def _move_one_pin(self, e: np.ndarray, d: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One random pin per sample redrawn from its prior (an independence proposal from
        the prior, so the Metropolis-Hastings ratio is just the consistency indicator)."""
        d_new = d.copy()
        redrawn = self.model.defects.sample_pin_offsets_m(1, rng, size=len(e))[:, 0]  # drawn before the pin
        pin = rng.integers(self.model.num_pins, size=len(e))
        d_new[np.arange(len(e)), pin] = redrawn
        if self.model.bendable is not None:
            d_new[np.arange(len(e)), pin] *= self.model.bendable[pin][:, None]
        accept = self.model.consistent(self.model.tip_offsets(e, d_new), self.failed_xy_m)
        return np.where(accept[:, None, None], d_new, d)
