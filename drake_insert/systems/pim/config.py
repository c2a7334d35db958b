"""PIM's parameters (paper Table I) and the paper's learned values."""

from dataclasses import dataclass, field

import numpy as np

from drake_insert.cell.contact_observation import ContactModelConfig
from drake_insert.common.validation import Check, CheckFinite, ScenarioError


@dataclass
class PimConfig:
    """PIM parameters. The first six are the paper's Table I (defaults from there)."""

    num_samples: int = 500  # Nsmp: history-consistent samples kept in the posterior
    num_generations: int = 10  # Ngen: CMA-ES generations per proposal
    population_size: int = 50  # Npop: CMA-ES population (poses evaluated per generation)
    num_elite: int = 15  # Nelite: CMA-ES parents (option CMA_mu), at most population_size
    sigma_x_m: float = 0.0003  # Σx: assumed std of the true nominal pose about the perceived one (m)
    sigma_y_m: float = 0.0003  # Σy: same along y (m)
    # Σθ: assumed std of the board's true yaw about the perceived one (rad). 0: PIM searches
    # the offset (x, y), as in the paper; > 0: the pose (x, y, θ) (docs/PARTS.md, "Yaw").
    sigma_yaw_rad: float = 0.0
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
    # What a failure tells PIM: "binary" (pass/fail; PimPolicy, the give-up threshold
    # above) or "contact" (also the averaged wrench of the collision; ContactPimPolicy,
    # which gives up from the posterior: see systems/pim/contact.py and docs/PIM.md).
    feedback: str = "contact"
    # contact: give up when the history's Bayes factor for "the task is insertable" against
    # "it is not" (the posterior odds over the prior odds) falls below this; on an
    # insertable task that happens with probability at most this (Ville's inequality), so
    # it is the false give-up rate on every part, whatever share of them is insertable.
    give_up_bayes_factor: float = 0.005
    # contact: also give up when P(the task is insertable | every failure so far) falls
    # below this (0: only the Bayes factor decides).
    give_up_insertable_probability: float = 0.0
    # contact: MCMC sweeps run once more before a give-up, to confirm it.
    give_up_confirm_sweeps: int = 16
    # contact: before a give-up, a second estimate from a fresh population this many times
    # num_samples, conditioned on the whole history, must agree (0: none). docs/PIM.md:
    # on the family's 3x6 variant 2 removes the false give-ups and nearly all the others.
    give_up_recheck_factor: float = 0.0
    # contact: the Bayes factor and P(insertable) from a second population of this many
    # samples, conditioned on the same failures, that never steers the search (0: the
    # search's own population). The search aims each attempt where its own insertable
    # samples agree, so a failure there removes more of them than of the posterior's
    # insertable mass (a winner's curse): an estimate from the same samples errs low.
    give_up_evidence_samples: int = 2000
    # contact: ... conditioned (on the whole history, then after every failure) once the
    # search's own Bayes factor falls below this or the level, whichever is larger (1: from
    # the first failure). Before that no give-up is near (the search's estimate errs low),
    # and the first proposals cost what they cost without it.
    give_up_evidence_start: float = 0.05
    # contact: the share of non-insertable hypotheses among the posterior's samples before
    # any failure (their prior share is 2-3 % in the paper regime; importance weights undo
    # the tilt), so that they stay represented; num_samples are insertable ones.
    uninsertable_sample_fraction: float = 0.2
    # contact: after each failure, lower that share towards B / (1 + B) (B the Bayes factor
    # below) so that both classes keep about half the samples once the history speaks
    # against insertability: B is then a ratio of two large counts, not of a few
    # insertable samples to hundreds. Off by default: it leaves the false give-ups where
    # they are (docs/PIM.md, "Give-up": the error is not the count of a few insertable
    # samples but the population's lost modes).
    balance_classes: bool = False
    # contact: MCMC sweeps over the resampled population after each failure.
    contact_move_sweeps: int = 8
    # contact: ... of which at least these many; the rest stop once 90 % of the samples are
    # distinct (no resampled duplicates left).
    contact_min_move_sweeps: int = 4
    contact: ContactModelConfig = field(default_factory=ContactModelConfig)
    # "online": after each inserted task, Σ is re-estimated from the inserted poses (each
    # within δ of that task's board error): the empirical mean square per axis, shrunk
    # towards the configured Σ with the weight of prior_pseudo_tasks tasks, and held
    # within [sigma_floor_m, sigma_ceiling_m]. "none": Σ stays as configured.
    prior_update: str = "none"
    prior_pseudo_tasks: float = 10.0
    sigma_floor_m: float = 0.00002
    sigma_ceiling_m: float = 0.001
    # The board error's prior: 0 for the Gaussian N(0, Σ²); > 2 for a bivariate Student t of
    # that many degrees of freedom with scale Σ (heavy tails, for a camera worse than Σ;
    # the online update then estimates the scale from the variance, Σ² = var (dof - 2) / dof).
    board_error_dof: float = 0.0

    def __post_init__(self) -> None:
        self.Validate()

    def Validate(self, path: str = "pim") -> None:
        CheckFinite(self, path)
        for name, high in (
            ("num_samples", 100000),
            ("num_generations", 1000),
            ("population_size", 10000),
            ("num_elite", 10000),
            ("num_move_sweeps", 1000),
            ("contact_move_sweeps", 1000),
        ):
            value = getattr(self, name)
            Check(1 <= value <= high, f"{path}.{name}", value, f"an integer in [1, {high}]")
        Check(self.population_size >= 2, f"{path}.population_size", self.population_size, ">= 2 (CMA-ES)")
        Check(
            self.num_elite <= self.population_size,
            f"{path}.num_elite",
            self.num_elite,
            f"<= pim.population_size = {self.population_size} (CMA-ES parents are drawn from the population)",
        )
        Check(self.num_candidates <= 100000, f"{path}.num_candidates", self.num_candidates, "<= 100000")
        for name in ("num_candidates", "rejection_budget_per_sample", "move_step_per_sigma", "sigma_x_m", "sigma_y_m"):
            value = getattr(self, name)
            Check(value >= 0, f"{path}.{name}", value, ">= 0")
        Check(
            self.sigma_x_m <= 0.01 and self.sigma_y_m <= 0.01,
            f"{path}.sigma_x_m",
            [self.sigma_x_m, self.sigma_y_m],
            "sigma_x_m, sigma_y_m in [0, 0.01] m",
        )
        Check(0 <= self.sigma_yaw_rad <= 0.1, f"{path}.sigma_yaw_rad", self.sigma_yaw_rad, "in [0, 0.1] rad")
        budget = self.rejection_budget_per_sample
        Check(budget <= 1000, f"{path}.rejection_budget_per_sample", budget, "<= 1000")
        Check(self.cma_sigma0_per_tolerance > 0, f"{path}.cma_sigma0_per_tolerance", self.cma_sigma0_per_tolerance, "> 0")
        Check(
            0.0 <= self.uninsertable_probability_threshold <= 1.0,
            f"{path}.uninsertable_probability_threshold",
            self.uninsertable_probability_threshold,
            "a probability in [0, 1]",
        )

        Check(self.feedback in ("binary", "contact"), f"{path}.feedback", self.feedback, "binary or contact")
        Check(self.prior_update in ("none", "online"), f"{path}.prior_update", self.prior_update, "none or online")
        Check(
            self.board_error_dof == 0 or 2 < self.board_error_dof <= 1000,
            f"{path}.board_error_dof",
            self.board_error_dof,
            "0 (Gaussian) or in (2, 1000] (Student t)",
        )
        Check(self.prior_pseudo_tasks > 0, f"{path}.prior_pseudo_tasks", self.prior_pseudo_tasks, "> 0")
        Check(
            0 < self.sigma_floor_m <= self.sigma_ceiling_m,
            f"{path}.sigma_floor_m",
            self.sigma_floor_m,
            f"in (0, sigma_ceiling_m = {self.sigma_ceiling_m}]",
        )
        Check(
            0.0 <= self.give_up_insertable_probability <= 1.0,
            f"{path}.give_up_insertable_probability",
            self.give_up_insertable_probability,
            "a probability in [0, 1]",
        )
        Check(
            0.0 <= self.give_up_bayes_factor <= 1.0,
            f"{path}.give_up_bayes_factor",
            self.give_up_bayes_factor,
            "a level in [0, 1] (a Bayes factor: the false give-up rate it allows)",
        )
        Check(
            0 <= self.contact_min_move_sweeps <= self.contact_move_sweeps,
            f"{path}.contact_min_move_sweeps",
            self.contact_min_move_sweeps,
            f"an integer in [0, pim.contact_move_sweeps = {self.contact_move_sweeps}]",
        )
        Check(
            0 <= self.give_up_confirm_sweeps <= 1000,
            f"{path}.give_up_confirm_sweeps",
            self.give_up_confirm_sweeps,
            "an integer in [0, 1000]",
        )
        Check(
            0.0 <= self.give_up_recheck_factor <= 100.0,
            f"{path}.give_up_recheck_factor",
            self.give_up_recheck_factor,
            "in [0, 100] (0: no second estimate)",
        )
        Check(
            0 <= self.give_up_evidence_samples <= 100_000,
            f"{path}.give_up_evidence_samples",
            self.give_up_evidence_samples,
            "an integer in [0, 100000] (0: the search's own population)",
        )
        Check(
            0.0 <= self.give_up_evidence_start <= 1.0,
            f"{path}.give_up_evidence_start",
            self.give_up_evidence_start,
            "a Bayes factor in [0, 1] (1: from the first failure)",
        )
        Check(
            0.0 < self.uninsertable_sample_fraction < 1.0,
            f"{path}.uninsertable_sample_fraction",
            self.uninsertable_sample_fraction,
            "a fraction in (0, 1)",
        )
        if isinstance(self.contact, dict):
            try:
                self.contact = ContactModelConfig(**self.contact)
            except ScenarioError as e:
                raise ScenarioError(f"{path}.{e}") from None
        self.contact.Validate(f"{path}.contact")

    @property
    def sigma_xy_m(self) -> np.ndarray:
        return np.array([self.sigma_x_m, self.sigma_y_m], dtype=float)


# Paper Table I, "Result" column: the PIM parameters learned by SLM (Σ kept at the default).
PAPER_LEARNED_PIM = dict(num_samples=334, num_generations=2, population_size=44, num_elite=15)
