"""PIM's maximizer (CMA-ES over the posterior's success probability, paper eq. 4) and the
dense-grid reference maximizer of the same posterior."""

import abc
import dataclasses
import math
from typing import cast

import numpy as np
from cma import purecma

from drake_insert.cell.components import (
    BoardSpec,
    ComponentSpec,
    DefectModel,
    tolerance_m,
)
from drake_insert.cell.contact_observation import AveragedWrench
from drake_insert.systems.pim.api import Proposal
from drake_insert.systems.pim.config import PimConfig
from drake_insert.systems.pim.posterior import TolerancePosterior


class _EliteCmaParameters(purecma.CMAESParameters):
    """The strategy parameters of cma's `purecma.CMAES` for PIM's 2-D (or, with yaw, 3-D) search with
    `num_elite` parents out of `popsize` samples (purecma itself always takes popsize/2):
    purecma's own weights and learning rates for mu = num_elite, computed as for
    2 * num_elite samples, then the population widened to popsize with zero weights and
    the two population-dependent constants (step-size damping, eigen-decomposition gap)
    recomputed for popsize with purecma's formulas."""

    def __init__(self, popsize: int, num_elite: int, dimension: int = 2):
        super().__init__(dimension, 2 * num_elite)
        n = self.dimension
        self.lam = popsize
        # Only the mu = num_elite positive weights are kept: tell() loops over the list, and
        # the zero weights' rank-mu terms (C += 0 x dx dx^T) and their share of sum(w)
        # change no bit, so dropping them leaves every result as with popsize weights.
        self.weights: list[float] = self.weights[: self.mu]
        self.damps = 2 * self.mueff / self.lam + 0.3 + self.cs
        self.lazy_gap_evals = 0.5 * n * self.lam * (self.c1 + self.cmu) ** -1 / n**2
        self.maxfevals = 100 * popsize + 150 * (n + 3) ** 2 * popsize**0.5  # purecma's default


class _FastCmaes(purecma.CMAES):
    """purecma's CMA-ES with the same arithmetic in fewer Python steps, so that its states
    and proposals are bit for bit purecma's with randn = rng.standard_normal: the strategy
    parameters come precomputed (purecma builds and evaluates them again per instance),
    and ask() draws the population's normals in one call (the same stream, in purecma's
    order: sample by sample, coordinate by coordinate) and forms m + B (sigma sqrt(D) z)
    with numpy in purecma's order of operations. tell() and stop() are purecma's."""

    def __init__(self, params: _EliteCmaParameters, rng: np.random.Generator):
        n = params.dimension
        self.params = params
        self.maxfevals = params.maxfevals
        self.ftarget = None
        self.rng = rng
        self.xmean = [0.0] * n
        self.sigma = 1.0
        self.pc = n * [0]
        self.ps = n * [0]
        self.C = purecma.DecomposingPositiveMatrix(n)
        self.counteval = 0
        self.fitvals: list[float] = []
        self.best = purecma.BestSolution()

    def ask(self) -> np.ndarray:
        """(popsize, dimension) candidates, as purecma's list of lists would hold them."""
        self.C.update_eigensystem(self.counteval, self.params.lazy_gap_evals)
        n = len(self.xmean)
        scale = np.array([self.sigma * eigenval**0.5 for eigenval in self.C.eigenvalues], float)
        z = scale * self.rng.standard_normal((self.params.lam, n))
        basis = np.array(self.C.eigenbasis, float)
        y = z[:, 0:1] * basis[:, 0]  # purecma's dot: sum over j of B[i][j] z[j], j in order
        for j in range(1, n):
            y = y + z[:, j : j + 1] * basis[:, j]
        candidates: np.ndarray = np.asarray(self.xmean, float) + y
        return candidates

    def tell(self, arx: np.ndarray, fitvals: list[float]) -> None:
        super().tell(np.asarray(arx).tolist(), fitvals)


class _PosteriorPolicy(abc.ABC):
    """What PimPolicy and GreedyReferencePolicy share: the posterior, the failure history
    (conditioned on lazily, at the next propose, so that the time of propose() is the whole
    computation per attempt), and the give-up rule."""

    def __init__(self, config: PimConfig, posterior: TolerancePosterior):
        self.config = config
        self.posterior = posterior
        self.rng = np.random.default_rng(0)
        self._pending_failures_m: list[np.ndarray] = []
        self._inserted_xy_m: list[np.ndarray] = []  # prior_update online: one per inserted task
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.posterior.reset(self.rng)
        self._pending_failures_m = []

    def report_failure(self, xy_m: np.ndarray, wrench: AveragedWrench | None = None) -> None:
        """Pass/fail: the wrench, if any, is not used (ContactPimPolicy uses it). xy_m: the
        offset (2,), or the pose (x, y, theta) of a turned attempt."""
        self._pending_failures_m.append(self.posterior.poses(xy_m)[0].copy())

    def report_success(self, xy_m: np.ndarray) -> None:
        """The task inserted at xy. With prior_update "online", Σ (for the next tasks) is
        re-estimated: the inserted pose is within δ of the task's board error, so per axis
        Σ² = (n0 Σ0² + Σ_i x_i²) / (n0 + n), clipped to [floor, ceiling] (for a Student t
        prior the same on its variance, dof / (dof - 2) Σ²)."""
        if self.config.prior_update != "online":
            return
        self._inserted_xy_m.append(np.asarray(xy_m, float).reshape(-1)[:2].copy())
        n0, n = self.config.prior_pseudo_tasks, len(self._inserted_xy_m)
        mean_square = np.sum(np.square(self._inserted_xy_m), axis=0)
        dof = self.config.board_error_dof
        to_var = dof / (dof - 2.0) if dof > 0 else 1.0  # a Student t's variance over its scale²
        sigma2 = (n0 * to_var * self.config.sigma_xy_m**2 + mean_square) / (n0 + n) / to_var
        sigma = np.clip(np.sqrt(sigma2), self.config.sigma_floor_m, self.config.sigma_ceiling_m)
        self.posterior.model.sigma_xy_m = sigma
        self.posterior.move_step_m = self.config.move_step_per_sigma * self.posterior.model.sigma_pose

    @property
    def sigma_xy_m(self) -> np.ndarray:
        """The Σ the prior uses now (the configured one unless updated online)."""
        return np.asarray(self.posterior.model.sigma_xy_m, float)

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
        return self.posterior.feasible_region_centres_m(np.arange(len(self.posterior.board_error_m)))[:, :2]

    def propose(self) -> Proposal:
        self._condition_on_pending()
        if self.posterior.exhausted:
            return Proposal(np.zeros(2), 0.0, True)
        pose, p = self._maximize()
        nominal = np.zeros(len(pose))
        ok = self.posterior.model.feasible(np.array([pose, nominal]), self.posterior.tip_offsets_m)
        if self._nominal_is_as_good(ok[0], ok[1]):
            pose, p = nominal, float(np.mean(ok[1]))  # = success_probability(0)
        return PoseProposal(pose, p, p < self.config.uninsertable_probability_threshold)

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


def PoseProposal(pose: np.ndarray, p: float, uninsertable: bool, insertable_probability: float = math.nan) -> Proposal:
    """A proposal from a pose (x, y) or (x, y, theta)."""
    pose = np.asarray(pose, float).reshape(-1)
    yaw = float(pose[2]) if len(pose) > 2 else 0.0
    return Proposal(pose[:2].copy(), p, uninsertable, insertable_probability, yaw_rad=yaw)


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
        # With yaw the search is 3-D; its step in theta turns the farthest pin by sigma0.
        self.step = np.full(2, self.sigma0_m)
        if config.sigma_yaw_rad > 0:
            r_max = float(np.max(np.linalg.norm(component.nominal_pin_xy_m(), axis=1), initial=0.0))
            self.step = np.append(self.step, self.sigma0_m / max(r_max, self.sigma0_m))
        popsize = int(config.population_size)
        self._cma_parameters = _EliteCmaParameters(popsize, int(min(config.num_elite, popsize)), len(self.step))
        super().__init__(config, TolerancePosterior.FromConfig(config, component, board, defects))

    def _maximize(self) -> tuple[np.ndarray, float]:
        post = self.posterior
        n_cand = min(self.config.num_candidates, len(post.board_error_m))
        chosen = self.rng.choice(len(post.board_error_m), size=n_cand, replace=False)
        dim = len(self.step)
        candidates = np.vstack([np.zeros((1, dim)), post.feasible_region_centres_m(chosen)])
        p = post.success_probability(candidates)
        best = int(np.argmax(p))
        best_xy, best_p = candidates[best], float(p[best])
        x0 = best_xy
        es = _FastCmaes(self._cma_parameters, self.rng)
        step = self.sigma0_m if dim == 2 else self.step  # the scalar keeps the 2-D arithmetic bit for bit
        for generation in range(self.config.num_generations):
            z = es.ask()
            xy = x0 + step * z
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
    their mean, i.e. near the middle of the best plateau rather than on its edge.

    With yaw (pim.sigma_yaw_rad > 0) the grid is 3-D: that (x, y) grid at each of the yaws
    spaced yaw_spacing_rad apart over ±(4 sigma_yaw) (default: the turn that moves the
    farthest pin by grid_spacing_m, so the grid is as fine at the pins as in (x, y)),
    with num_samples_yaw samples (its cost grows with the yaws each sample fits at)."""

    def __init__(
        self,
        config: PimConfig,
        component: ComponentSpec,
        board: BoardSpec,
        defects: DefectModel,
        num_samples: int = 20000,
        grid_spacing_m: float = 2e-5,
        num_samples_yaw: int = 5000,
        yaw_spacing_rad: float | None = None,
    ):
        yaw = config.sigma_yaw_rad > 0
        ref_config = dataclasses.replace(config, num_samples=num_samples_yaw if yaw else num_samples)
        half_width_m = 4.0 * config.sigma_xy_m + defects.rho_max_m + grid_spacing_m
        self.grid_spacing_m = grid_spacing_m
        self.grid_shape = cast(tuple[int, int], tuple(int(v) for v in 2 * np.ceil(half_width_m / grid_spacing_m) + 1))
        self.grid_origin_m = -0.5 * (np.array(self.grid_shape) - 1) * grid_spacing_m
        self.grid_yaw_rad: np.ndarray = np.zeros(0)
        if yaw:
            if yaw_spacing_rad is None:
                r_max = float(np.max(np.linalg.norm(component.nominal_pin_xy_m(), axis=1), initial=0.0))
                yaw_spacing_rad = grid_spacing_m / max(r_max, grid_spacing_m)
            half = int(math.ceil(4.0 * config.sigma_yaw_rad / yaw_spacing_rad))
            self.grid_yaw_rad = np.arange(-half, half + 1) * yaw_spacing_rad
        super().__init__(ref_config, TolerancePosterior.FromConfig(ref_config, component, board, defects))

    def _maximize(self) -> tuple[np.ndarray, float]:
        if len(self.grid_yaw_rad):
            p = self.posterior.grid_success_probability_yaw(
                self.grid_origin_m, self.grid_spacing_m, self.grid_shape, self.grid_yaw_rad
            )
            middle = _PlateauMiddle(p)  # (yaw, i, j)
            xy = self.grid_origin_m + middle[1:] * self.grid_spacing_m
            pose = np.append(xy, self.grid_yaw_rad[middle[0]])
            return pose, float(self.posterior.success_probability(pose))
        p = self.posterior.grid_success_probability(self.grid_origin_m, self.grid_spacing_m, self.grid_shape)
        xy = self.grid_origin_m + _PlateauMiddle(p) * self.grid_spacing_m
        return xy, float(self.posterior.success_probability(xy))


def _PlateauMiddle(p: np.ndarray) -> np.ndarray:
    """The index of p's maximum nearest the mean of all its maxima: the middle of the best
    plateau rather than its edge."""
    best = np.argwhere(p == p.max())
    middle: np.ndarray = best[np.argmin(np.sum((best - best.mean(axis=0)) ** 2, axis=1))]
    return middle
