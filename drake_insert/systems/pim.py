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
"""

import abc
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.optimize
from cma import purecma

from drake_insert.components import BoardSpec, ComponentSpec, DefectModel, tolerance_m


@dataclass
class Proposal:
    """The next pose to try and what the policy believes about it."""

    xy_m: np.ndarray  # (2,) socket offset relative to the perceived nominal pose
    success_probability: float  # the policy's estimate in [0, 1]; nan if it has none
    uninsertable: bool  # the policy gives up: it believes no pose will succeed


class AdaptationPolicy(Protocol):
    def reset(self, seed: int) -> None: ...  # new task; deterministic given seed

    def propose(self) -> Proposal: ...  # next pose to try

    def report_failure(self, xy_m: np.ndarray) -> None: ...  # the last tried pose collided


@dataclass
class PimConfig:
    """PIM parameters. The first six are the paper's Table I (defaults from there)."""

    num_samples: int = 500  # Nsmp: history-consistent samples kept in the posterior
    num_generations: int = 10  # Ngen: CMA-ES generations per proposal
    population_size: int = 50  # Npop: CMA-ES population (poses evaluated per generation)
    num_elite: int = 15  # Nelite: CMA-ES parents (option CMA_mu), at most population_size
    sigma_x_m: float = 0.0003  # Σx: assumed std of the true nominal pose about the perceived one (m)
    sigma_y_m: float = 0.0003  # Σy: same along y (m)
    # Give up when the best pose found has an estimated success probability below this.
    uninsertable_probability_threshold: float = 0.035
    # Samples whose feasible-region centres are scored to start CMA-ES (the nominal pose
    # is always scored too); the objective is piecewise constant, so the start matters.
    num_candidates: int = 64
    # The nominal pose replaces the maximizer unless the maximizer is better by more than
    # this many standard errors (a McNemar z-score over the samples that succeed at exactly
    # one of the two; dimensionless): the estimate is a fraction of num_samples samples, and
    # where it is flat (around the nominal pose before any failure) its argmax drifts on
    # sampling noise. 3 rather than 2 because the maximizer is the best of hundreds of poses.
    nominal_preference_z: float = 3.0
    # Initial CMA-ES step, as a fraction of the tolerance delta (dimensionless).
    cma_sigma0_per_tolerance: float = 0.5
    # Replenishment after a failure: prior draws tried by rejection, in multiples of
    # num_samples (dimensionless); the rest are duplicates of survivors moved by MCMC.
    rejection_budget_per_sample: float = 4.0
    num_move_sweeps: int = 5  # MCMC sweeps over the duplicated samples
    # Random-walk step of the board-error MCMC move, as a fraction of sigma_x/y (dimensionless).
    move_step_per_sigma: float = 0.5

    def __post_init__(self):
        for name in ("num_samples", "num_generations", "population_size", "num_elite", "num_move_sweeps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"PimConfig.{name}: {getattr(self, name)!r} must be an integer >= 1")
        if self.population_size < 2:
            raise ValueError(f"PimConfig.population_size: {self.population_size!r} must be >= 2 (CMA-ES)")
        if self.num_candidates < 0 or self.rejection_budget_per_sample < 0 or self.move_step_per_sigma < 0:
            raise ValueError("PimConfig: num_candidates, rejection_budget_per_sample and move_step_per_sigma must be >= 0")
        if not self.cma_sigma0_per_tolerance > 0:
            raise ValueError(f"PimConfig.cma_sigma0_per_tolerance: {self.cma_sigma0_per_tolerance!r} must be > 0")
        if min(self.sigma_x_m, self.sigma_y_m) < 0:
            raise ValueError(f"PimConfig.sigma_x_m/sigma_y_m: ({self.sigma_x_m}, {self.sigma_y_m}) must be >= 0")
        if not 0.0 <= self.uninsertable_probability_threshold <= 1.0:
            raise ValueError(
                f"PimConfig.uninsertable_probability_threshold: {self.uninsertable_probability_threshold!r} "
                "must be a probability in [0, 1]"
            )

    @property
    def sigma_xy_m(self) -> np.ndarray:
        return np.array([self.sigma_x_m, self.sigma_y_m], dtype=float)


# Paper Table I, "Result" column: the PIM parameters learned by SLM (Σ kept at the default).
PAPER_LEARNED_PIM = dict(num_samples=334, num_generations=2, population_size=44, num_elite=15)


@dataclass
class ToleranceModel:
    """PIM's generative model of one task: board error e ~ N(0, diag(sigma²)) (the true
    nominal pose about the perceived one) and pin offsets d ~ DefectModel."""

    delta_m: float
    sigma_xy_m: np.ndarray  # (2,)
    defects: DefectModel
    num_pins: int

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """n prior samples: board errors e (n, 2) and pin offsets d (n, num_pins, 2)."""
        board_error_m = rng.standard_normal((n, 2)) * self.sigma_xy_m
        return board_error_m, self.defects.sample_pin_offsets_m(self.num_pins, rng, size=n)

    def board_error_log_density(self, board_error_m: np.ndarray) -> np.ndarray:
        """Unnormalized log prior density of board errors (n, 2); axes with sigma 0 are
        held at 0 by every move, so they are left out."""
        scale = np.where(self.sigma_xy_m > 0, self.sigma_xy_m, 1.0)
        return -0.5 * np.sum((board_error_m / scale) ** 2, axis=-1)

    def feasible(self, xy_m: np.ndarray, tip_offsets_m: np.ndarray) -> np.ndarray:
        """(M, N): whether each pose xy (M, 2) succeeds for each sample with tip offsets c
        (N, num_pins, 2). This is components.feasible_offsets with the board error folded
        into c, evaluated pin by pin on contiguous (M, N) arrays: numpy reductions over the
        short pin and xy axes are several times slower. Every probability and consistency
        test goes through here, so they agree to the last bit. Computed in the dtype of c."""
        dtype = tip_offsets_m.dtype
        xy = np.asarray(xy_m, dtype=dtype)
        x, y = xy[:, 0:1], xy[:, 1:2]
        cx, cy = np.ascontiguousarray(tip_offsets_m[..., 0].T), np.ascontiguousarray(tip_offsets_m[..., 1].T)
        ok = np.ones((len(x), tip_offsets_m.shape[0]), dtype=bool)
        dx, dy, inside = np.empty(ok.shape, dtype), np.empty(ok.shape, dtype), np.empty(ok.shape, dtype=bool)
        delta2 = dtype.type(self.delta_m * self.delta_m)
        for k in range(tip_offsets_m.shape[1]):
            np.add(x, cx[k], out=dx)
            np.add(y, cy[k], out=dy)
            np.multiply(dx, dx, out=dx)
            np.multiply(dy, dy, out=dy)
            np.add(dx, dy, out=dx)
            ok &= np.less_equal(dx, delta2, out=inside)
        return ok

    def consistent(self, tip_offsets_m: np.ndarray, failed_xy_m: np.ndarray) -> np.ndarray:
        """(N,) whether each sample (N, num_pins, 2) makes every failed pose (F, 2) infeasible."""
        return ~np.any(self.feasible(failed_xy_m, tip_offsets_m), axis=0)


def tip_offsets(board_error_m: np.ndarray, pin_offsets_m: np.ndarray) -> np.ndarray:
    """c = d - e (n, num_pins, 2): where each pin tip sits relative to its true hole when
    the socket is at the perceived nominal pose. In float32 (resolution ~1e-11 m at these
    sizes), which makes the feasibility tests about twice as fast as in float64."""
    return (pin_offsets_m - board_error_m[:, None, :]).astype(np.float32)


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
    move_step_m: np.ndarray  # (2,) random-walk std of the board-error move
    board_error_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (N, 2) e
    # (N, num_pins, 2) d, each row's bent pins first (pins are exchangeable).
    pin_offsets_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    # (N, K, 2) c = d - e over the first K pins, K = 1 + the most bent pins of any sample:
    # the other pins are straight, so their c is bitwise that of an included straight pin.
    tip_offsets_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    failed_xy_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (F, 2)
    exhausted: bool = False

    @classmethod
    def FromConfig(cls, config: PimConfig, component: ComponentSpec, board: BoardSpec, defects: DefectModel):
        model = ToleranceModel(tolerance_m(component, board), config.sigma_xy_m, defects, component.num_pins)
        return cls(
            model=model,
            num_samples=int(config.num_samples),
            rejection_budget_per_sample=config.rejection_budget_per_sample,
            num_move_sweeps=int(config.num_move_sweeps),
            move_step_m=config.move_step_per_sigma * config.sigma_xy_m,
        )

    def reset(self, rng: np.random.Generator) -> None:
        """Forgets the history and draws num_samples from the prior."""
        self._set_samples(*self.model.sample(self.num_samples, rng))
        self.failed_xy_m = np.zeros((0, 2))
        self.exhausted = False

    def condition(self, failed_xy_m: np.ndarray, rng: np.random.Generator) -> None:
        """Adds failed poses (F, 2) to the history, drops the samples they contradict and
        refills the set to num_samples."""
        failed_xy_m = np.asarray(failed_xy_m, float).reshape(-1, 2)
        self.failed_xy_m = np.vstack([self.failed_xy_m, failed_xy_m])
        keep = self.model.consistent(self.tip_offsets_m, failed_xy_m)
        e, d = self.board_error_m[keep], self.pin_offsets_m[keep]
        e, d = self._refill_by_rejection(e, d, rng)
        e, d = self._refill_by_moves(e, d, rng)
        self._set_samples(e, d)
        self.exhausted = len(e) == 0

    def success_probability(self, xy_m: np.ndarray) -> np.ndarray:
        """Estimated P(success) at poses (..., 2): the fraction of history-consistent
        samples for which the pose is feasible (exactly 0 at every failed pose)."""
        xy = np.asarray(xy_m, float)
        flat = xy.reshape(-1, 2)
        if self.exhausted or len(flat) == 0:
            return np.zeros(xy.shape[:-1])
        chunk = max(1, 2**20 // max(1, len(self.board_error_m)))  # keeps (M, N) temporaries ~8 MB
        p = np.concatenate(
            [np.mean(self.model.feasible(flat[i : i + chunk], self.tip_offsets_m), axis=1) for i in range(0, len(flat), chunk)]
        )
        return p.reshape(xy.shape[:-1])

    def feasible_region_centres_m(self, index: np.ndarray) -> np.ndarray:
        """(len(index), 2) a central pose of the feasible set of samples `index`: the
        bounding-box centre of their hole discs (centres -c_k); e itself without bent pins."""
        centres = -self.tip_offsets_m[index].astype(float)
        return 0.5 * (centres.min(axis=1) + centres.max(axis=1))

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
        r = int(math.ceil(self.model.delta_m / spacing_m + 0.5))
        steps = np.arange(-r, r + 1)
        chunk = max(1, 2**20 // len(steps) ** 2)
        for start in range(0, n, chunk):
            tips = self.tip_offsets_m[start : start + chunk]
            centre = np.rint((-tips[:, 0] - origin_m) / spacing_m).astype(int)  # (n, 2) grid index
            # (n, P) grid x and y of the patch, computed like the poses the policy returns.
            gx = (origin_m[0] + (centre[:, 0:1] + steps) * spacing_m).astype(tips.dtype)
            gy = (origin_m[1] + (centre[:, 1:2] + steps) * spacing_m).astype(tips.dtype)
            delta2 = tips.dtype.type(self.model.delta_m * self.model.delta_m)
            ok = np.ones((len(tips), len(steps), len(steps)), dtype=bool)
            for k in range(tips.shape[1]):
                dx, dy = gx + tips[:, k, 0:1], gy + tips[:, k, 1:2]
                ok &= (dx * dx)[:, :, None] + (dy * dy)[:, None, :] <= delta2
            s, a, b = np.nonzero(ok)
            ix, iy = centre[s, 0] + steps[a], centre[s, 1] + steps[b]
            inside = (ix >= 0) & (ix < shape[0]) & (iy >= 0) & (iy < shape[1])
            counts += np.bincount(ix[inside] * shape[1] + iy[inside], minlength=counts.size)
        return (counts / n).reshape(shape)

    def _set_samples(self, board_error_m: np.ndarray, pin_offsets_m: np.ndarray) -> None:
        bent = (pin_offsets_m[..., 0] != 0.0) | (pin_offsets_m[..., 1] != 0.0)
        order = np.argsort(~bent, axis=1)  # bent pins first
        self.board_error_m = board_error_m
        self.pin_offsets_m = pin_offsets_m[np.arange(len(order))[:, None], order]
        num_pins = min(self.model.num_pins, int(bent.sum(axis=1).max(initial=0)) + 1)
        self.tip_offsets_m = tip_offsets(board_error_m, self.pin_offsets_m[:, :num_pins])

    def _refill_by_rejection(self, e, d, rng):
        """Appends prior draws consistent with the history, at most the budget of draws, in
        batches of four times the shortfall (most draws are accepted after a few failures)."""
        budget = int(self.rejection_budget_per_sample * self.num_samples)
        while len(e) < self.num_samples and budget > 0:
            batch = min(budget, max(64, 4 * (self.num_samples - len(e))))
            e_new, d_new = self.model.sample(batch, rng)
            budget -= len(e_new)
            ok = np.flatnonzero(self.model.consistent(tip_offsets(e_new, d_new), self.failed_xy_m))
            ok = ok[: self.num_samples - len(e)]
            e, d = np.concatenate([e, e_new[ok]]), np.concatenate([d, d_new[ok]])
        return e, d

    def _refill_by_moves(self, e, d, rng):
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

    def _move_board_error(self, e, d, rng):
        """Random-walk Metropolis on e with d held fixed."""
        e_new = e + rng.standard_normal(e.shape) * self.move_step_m
        log_ratio = self.model.board_error_log_density(e_new) - self.model.board_error_log_density(e)
        accept = np.log(rng.random(len(e))) < log_ratio
        accept &= self.model.consistent(tip_offsets(e_new, d), self.failed_xy_m)
        return np.where(accept[:, None], e_new, e)

    def _move_one_pin(self, e, d, rng):
        """One random pin per sample redrawn from its prior (an independence proposal from
        the prior, so the Metropolis-Hastings ratio is just the consistency indicator)."""
        d_new = d.copy()
        d_new[np.arange(len(e)), rng.integers(self.model.num_pins, size=len(e))] = (
            self.model.defects.sample_pin_offsets_m(1, rng, size=len(e))[:, 0]
        )
        accept = self.model.consistent(tip_offsets(e, d_new), self.failed_xy_m)
        return np.where(accept[:, None, None], d_new, d)


class _EliteCmaParameters(purecma.CMAESParameters):
    """The strategy parameters of cma's `purecma.CMAES` for PIM's 2-D search with
    `num_elite` parents out of `popsize` samples (purecma itself always takes popsize/2):
    purecma's own weights and learning rates for mu = num_elite, computed as for
    2 * num_elite samples, then the population widened to popsize with zero weights and
    the two population-dependent constants (step-size damping, eigen-decomposition gap)
    recomputed for popsize with purecma's formulas."""

    def __init__(self, popsize: int, num_elite: int):
        super().__init__(2, 2 * num_elite)
        n = self.dimension
        self.lam = popsize
        self.weights = (self.weights + [0.0] * popsize)[:popsize]
        self.damps = 2 * self.mueff / self.lam + 0.3 + self.cs
        self.lazy_gap_evals = 0.5 * n * self.lam * (self.c1 + self.cmu) ** -1 / n**2


class _PosteriorPolicy(abc.ABC):
    """What PimPolicy and GreedyReferencePolicy share: the posterior, the failure history
    (conditioned on lazily, at the next propose, so that the time of propose() is the whole
    computation per attempt), and the give-up rule."""

    def __init__(self, config: PimConfig, posterior: TolerancePosterior):
        self.config = config
        self.posterior = posterior
        self.rng = np.random.default_rng(0)
        self._pending_failures_m: list[np.ndarray] = []
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.posterior.reset(self.rng)
        self._pending_failures_m = []

    def report_failure(self, xy_m: np.ndarray) -> None:
        self._pending_failures_m.append(np.asarray(xy_m, float).reshape(2).copy())

    @property
    def history_unexplained(self) -> bool:
        """True when no sample of the model explains the failures seen so far."""
        self._condition_on_pending()
        return self.posterior.exhausted

    def success_probability(self, xy_m: np.ndarray) -> np.ndarray:
        """Estimated P(success) at poses (..., 2) given every failure reported so far."""
        self._condition_on_pending()
        return self.posterior.success_probability(xy_m)

    def belief_points_m(self) -> np.ndarray:
        """(N, 2) the feasible-region centre of each history-consistent sample, as of the
        last propose() (for viewers: it conditions on nothing, so it changes no state)."""
        return self.posterior.feasible_region_centres_m(np.arange(len(self.posterior.board_error_m)))

    def propose(self) -> Proposal:
        self._condition_on_pending()
        if self.posterior.exhausted:
            return Proposal(np.zeros(2), 0.0, True)
        xy_m, p = self._maximize()
        ok = self.posterior.model.feasible(np.array([xy_m, np.zeros(2)]), self.posterior.tip_offsets_m)
        if self._nominal_is_as_good(ok[0], ok[1]):
            xy_m, p = np.zeros(2), float(np.mean(ok[1]))  # = success_probability(0)
        return Proposal(xy_m, p, p < self.config.uninsertable_probability_threshold)

    def _nominal_is_as_good(self, ok_xy: np.ndarray, ok_nominal: np.ndarray) -> bool:
        """Whether the nominal pose has some support and xy is not significantly better,
        given which samples each one is feasible for."""
        only_xy, only_nominal = int(np.sum(ok_xy & ~ok_nominal)), int(np.sum(ok_nominal & ~ok_xy))
        return bool(ok_nominal.any()) and only_xy - only_nominal <= self.config.nominal_preference_z * math.sqrt(
            only_xy + only_nominal
        )

    @abc.abstractmethod
    def _maximize(self) -> tuple[np.ndarray, float]:
        """The pose of highest estimated success probability, and that probability."""

    def _condition_on_pending(self) -> None:
        if self._pending_failures_m:
            self.posterior.condition(np.array(self._pending_failures_m), self.rng)
            self._pending_failures_m = []


class PimPolicy(_PosteriorPolicy):
    """PIM: argmax over x of the sampled eq. (4), found with CMA-ES.

    CMA-ES starts at the best of a cheap candidate set (the nominal pose and the
    feasible-region centres of num_candidates samples) with step sigma0 ~ delta, and
    returns the best pose evaluated. It runs in normalized coordinates x = x0 + sigma0 * z,
    so every search starts from the same state (mean 0, step 1). The CMA-ES is cma's
    `purecma.CMAES` with Nelite parents (`_EliteCmaParameters`): for a 2-D search its
    per-generation cost is ~0.5 ms against ~3 ms for `cma.CMAEvolutionStrategy`, whose
    bookkeeping (solution archives keyed by every candidate's bytes) was most of PIM's
    computation at Table I's population sizes."""

    def __init__(self, config: PimConfig, component: ComponentSpec, board: BoardSpec, defects: DefectModel):
        self.sigma0_m = config.cma_sigma0_per_tolerance * tolerance_m(component, board)
        popsize = int(config.population_size)
        self._cma_parameters = _EliteCmaParameters(popsize, int(min(config.num_elite, popsize)))
        super().__init__(config, TolerancePosterior.FromConfig(config, component, board, defects))

    def _normal(self, mean: float, std: float) -> float:
        """purecma's `randn`: draws from the policy's seeded stream."""
        return mean + std * self.rng.standard_normal()

    def _maximize(self) -> tuple[np.ndarray, float]:
        post = self.posterior
        n_cand = min(self.config.num_candidates, len(post.board_error_m))
        chosen = self.rng.choice(len(post.board_error_m), size=n_cand, replace=False)
        candidates = np.vstack([np.zeros((1, 2)), post.feasible_region_centres_m(chosen)])
        p = post.success_probability(candidates)
        best = int(np.argmax(p))
        best_xy, best_p = candidates[best], float(p[best])
        x0 = best_xy
        es = purecma.CMAES([0.0, 0.0], 1.0, popsize=self._cma_parameters.lam, randn=self._normal)
        es.params = self._cma_parameters
        for generation in range(self.config.num_generations):
            z = es.ask()
            xy = x0 + self.sigma0_m * np.array(z)
            p = post.success_probability(xy)
            i = int(np.argmax(p))
            if p[i] > best_p:
                best_xy, best_p = xy[i], float(p[i])
            if generation + 1 == self.config.num_generations:
                break  # the last update would be unused
            es.tell(z, list(-p))
            if es.stop():  # e.g. 'tolfun': the population sits on one plateau of P
                break
        return best_xy.copy(), best_p


class GreedyReferencePolicy(_PosteriorPolicy):
    """The quality reference: maximizes the same posterior as PIM, with many more samples,
    over a dense grid of spacing grid_spacing_m covering ±(4 sigma + rho_max) about the
    nominal pose. Slow. Among grid points tied at the maximum it takes the one nearest to
    their mean, i.e. near the middle of the best plateau rather than on its edge."""

    def __init__(
        self,
        config: PimConfig,
        component: ComponentSpec,
        board: BoardSpec,
        defects: DefectModel,
        num_samples: int = 20000,
        grid_spacing_m: float = 2e-5,
    ):
        ref_config = dataclasses.replace(config, num_samples=num_samples)
        half_width_m = 4.0 * config.sigma_xy_m + defects.rho_max_m + grid_spacing_m
        self.grid_spacing_m = grid_spacing_m
        self.grid_shape = tuple(int(v) for v in 2 * np.ceil(half_width_m / grid_spacing_m) + 1)
        self.grid_origin_m = -0.5 * (np.array(self.grid_shape) - 1) * grid_spacing_m
        super().__init__(ref_config, TolerancePosterior.FromConfig(ref_config, component, board, defects))

    def _maximize(self) -> tuple[np.ndarray, float]:
        p = self.posterior.grid_success_probability(self.grid_origin_m, self.grid_spacing_m, self.grid_shape)
        best = np.argwhere(p == p.max())
        middle = best[np.argmin(np.sum((best - best.mean(axis=0)) ** 2, axis=1))]
        xy = self.grid_origin_m + middle * self.grid_spacing_m
        return xy, float(self.posterior.success_probability(xy))


class RandomPolicy:
    """The paper's baseline: the nominal pose first, then poses drawn from N(0, diag(sigma²))
    about it, ignoring the history. Never gives up."""

    def __init__(self, sigma_x_m: float, sigma_y_m: float):
        self.sigma_xy_m = np.array([sigma_x_m, sigma_y_m], dtype=float)
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.num_proposed = 0

    def propose(self) -> Proposal:
        xy = np.zeros(2) if self.num_proposed == 0 else self.rng.standard_normal(2) * self.sigma_xy_m
        self.num_proposed += 1
        return Proposal(xy, math.nan, False)

    def report_failure(self, xy_m: np.ndarray) -> None:
        pass


class SpiralPolicy:
    """Archimedean spiral r = pitch * theta / (2 pi) from the nominal pose, with points
    spaced pitch_m apart along the arc (so with pitch = delta every pose of the covered
    disc is within about delta / sqrt(2) of a tried one). Never gives up."""

    def __init__(self, pitch_m: float):
        self.pitch_m = float(pitch_m)
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.num_proposed = 0

    def point_m(self, n: int) -> np.ndarray:
        """The n-th spiral point (n = 0 is the nominal pose): arc length n * pitch."""
        if n == 0:
            return np.zeros(2)
        b = self.pitch_m / (2.0 * np.pi)
        arc_m = lambda t: 0.5 * b * (t * np.sqrt(1.0 + t * t) + np.arcsinh(t))  # noqa: E731
        target = n * self.pitch_m
        theta = scipy.optimize.brentq(lambda t: arc_m(t) - target, 0.0, 2.0 * np.sqrt(target / b) + 1.0)
        return b * theta * np.array([np.cos(theta), np.sin(theta)])

    def propose(self) -> Proposal:
        xy = self.point_m(self.num_proposed)
        self.num_proposed += 1
        return Proposal(xy, math.nan, False)

    def report_failure(self, xy_m: np.ndarray) -> None:
        pass
