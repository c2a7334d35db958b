"""The paper's learning objectives (Sec. V-C), as picklable objectives for the learner.

- `PimObjective` (group `pim`): PIM on the geometric simulator over a fixed set of
  defective tasks, reward eq. (6) averaged over the tasks.
- `EpisodeObjective` (groups `low` and `all`): full-physics insertion episodes, reward
  eq. (5) averaged over the episodes; `low` uses feasible nominal poses (a perfect socket
  and perception, as the paper did on hardware), `all` infeasible ones (perception error
  and bent pins, as in the paper's fine-tuning).

Only the scenario file, its overrides and seeds cross process boundaries; each worker
loads the scenario and builds its own diagrams.
"""

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from drake_insert.episode.rewards import PimReward
from drake_insert.learning.objective import Evaluation

Value = float | int


@dataclass
class PimObjective:
    """Eq. (6) over `num_tasks` defective tasks: tasks from the scenario's defect and
    perception models whose socket has at least one bent pin (the paper's "defected chip
    insertion poses")."""

    scenario_file: str
    overrides: tuple = ()
    num_tasks: int = 100
    task_seed: int = 2024
    max_trials: int = 20
    metric_names: tuple = ("success_rate", "mean_trials", "t_comp_s")

    def Definition(self) -> dict:
        """What defines this objective (run.yaml; a resumed run must have the same)."""
        return {
            "scenario": str(self.scenario_file),
            "overrides": list(self.overrides),
            "tasks": self.num_tasks,
            "task_seed": self.task_seed,
            "max_trials": self.max_trials,
        }

    def tasks(self):
        from drake_insert.cell.components import pin_tolerances_m
        from drake_insert.episode.tasks import SampleTasks
        from drake_insert.scenario import LoadScenario

        scenario = LoadScenario(self.scenario_file, list(self.overrides))
        delta = pin_tolerances_m(scenario.component, scenario.board)
        chosen, batch = [], 0
        while len(chosen) < self.num_tasks:
            for task in SampleTasks(scenario, 4 * self.num_tasks, self.task_seed + batch):
                if np.any(np.linalg.norm(task.pin_offsets_m, axis=1) > 0.0):
                    chosen.append(task)
            batch += 1
        return scenario, delta, chosen[: self.num_tasks]

    def evaluate(self, params: Mapping[str, Value], seed: int) -> Evaluation:
        from drake_insert.episode.tasks import RunTask, TaskWrenchModel
        from drake_insert.parameters import ApplyParams
        from drake_insert.systems.pim.factory import MakePolicy

        scenario, delta, tasks = self.tasks()
        scenario = ApplyParams(scenario, {k: v for k, v in params.items() if k.startswith("pim.")})
        policy = MakePolicy("pim", scenario, scenario.pim)
        # Contact feedback: each failure comes with its simulated wrench, as in pim-bench.
        wrench_model = None
        if scenario.pim.feedback == "contact":
            wrench_model = TaskWrenchModel.FromComponent(scenario.pim.contact, scenario.component, delta)
        rewards, trials, successes, t_comp = [], [], [], []
        for i, task in enumerate(tasks):
            result = RunTask(policy, task, delta, self.max_trials, seed + i, wrench_model)
            t = float(np.sum(result.t_comp_s))
            rewards.append(PimReward(not result.success, result.attempts, t))
            trials.append(result.attempts)
            successes.append(result.success)
            t_comp.append(t)
        return Evaluation(
            reward=float(np.mean(rewards)),
            metrics={
                "success_rate": float(np.mean(successes)),
                "mean_trials": float(np.mean(trials)),
                "t_comp_s": float(np.mean(t_comp)),
            },
        )


@dataclass
class PimFamilyObjective:
    """Eq. (1)'s expectation over component types for the `pim` group: eq. (6) over tasks
    spread evenly over a family of parts (one PimObjective of num_tasks / len(parts)
    tasks each, the remainder to the first parts), averaged over all the tasks."""

    parts: tuple  # ((name, overrides), ...)
    scenario_file: str
    num_tasks: int = 108
    metric_names: tuple = ("success_rate", "mean_trials", "t_comp_s")

    def objectives(self) -> list[PimObjective]:
        n, parts = self.num_tasks, self.parts
        return [
            PimObjective(self.scenario_file, tuple(overrides), num_tasks=n // len(parts) + (k < n % len(parts)))
            for k, (_, overrides) in enumerate(parts)
        ]

    def Definition(self) -> dict:
        """What defines this objective (run.yaml; a resumed run must have the same)."""
        return {"family": {name: o.Definition() for (name, _), o in zip(self.parts, self.objectives())}}

    def evaluate(self, params: Mapping[str, Value], seed: int) -> Evaluation:
        results = [(o.num_tasks, o.evaluate(params, seed + 1000 * k)) for k, o in enumerate(self.objectives())]
        total = sum(n for n, _ in results)
        mean = lambda get: float(sum(n * get(e) for n, e in results) / total)  # noqa: E731
        return Evaluation(
            reward=mean(lambda e: e.reward),
            metrics={name: mean(lambda e, name=name: e.metrics[name]) for name in self.metric_names},
        )


@dataclass
class EpisodeObjective:
    """Eq. (5) averaged over `num_episodes` full-physics episodes (seeds derived from the
    evaluation seed). feasible=True: perfect socket and perception; False: component
    instances drawn from the scenario's defect and perception models for which the
    perceived pose x* collides but some pose inserts (InfeasibleNominalInstance), the same
    num_episodes instances (from task_seed) for every candidate, so that candidates are
    compared on the same sockets, as on the robot.

    occt_latency_model: OCCT's latency model in these episodes. "recorded" (the default)
    charges t_insert for OCCT's planning (drawn per episode seed from its recorded planning
    times) and the command latency, as on the robot; "fixed" uses the scenario's
    occt.fixed_latency_s (0 s by default, the tests' timeline). A --set of
    occt.latency_model in `overrides` wins."""

    scenario_file: str
    overrides: tuple = ()
    feasible: bool = True
    num_episodes: int = 1
    task_seed: int = 2024
    occt_latency_model: str = "recorded"
    metric_names: tuple = (
        "t_insert_s",
        "collisions",
        "peak_force_N",
        "sensor_force_N",
        "infeasible",
        "failed",
        "attempts",
        "sim_time_s",
    )

    def Definition(self) -> dict:
        """What defines this objective (run.yaml; a resumed run must have the same)."""
        return {
            "scenario": str(self.scenario_file),
            "overrides": list(self.overrides),
            "episodes": self.num_episodes,
            "task_seed": self.task_seed,
            "feasible": self.feasible,
            "occt_latency_model": self.occt_latency_model,
        }

    def __post_init__(self):
        from drake_insert.common.validation import Check
        from drake_insert.systems.occt.config import LATENCY_MODELS

        Check(
            self.occt_latency_model in LATENCY_MODELS,
            "occt_latency_model",
            self.occt_latency_model,
            f"one of {LATENCY_MODELS}",
        )

    def scenario(self):
        from drake_insert.scenario import LoadScenario

        overrides = [f"occt.latency_model={self.occt_latency_model}", *self.overrides]
        if self.feasible:
            overrides += ["instance.sample_defects=false", "instance.sample_perception_error=false"]
        return LoadScenario(self.scenario_file, overrides)

    def episode(self, params: Mapping[str, Value], seed: int, k: int, scenario=None) -> dict:
        """The report of episode k of an evaluation with this seed (its socket is the k-th
        of task_seed's, the same for every params)."""
        from drake_insert.episode.run import RunEpisode

        scenario = scenario if scenario is not None else self.scenario()
        episode_seed = int(np.random.SeedSequence([seed, k]).generate_state(1)[0])
        task_seed = int(np.random.SeedSequence([self.task_seed, k]).generate_state(1)[0])
        instance = None if self.feasible else InfeasibleNominalInstance(scenario, task_seed)
        return RunEpisode(scenario, params=dict(params), seed=episode_seed, instance=instance).report

    def evaluate(self, params: Mapping[str, Value], seed: int) -> Evaluation:
        scenario = self.scenario()
        rows = [self.episode(params, seed, k, scenario) for k in range(self.num_episodes)]
        return self.Aggregate(rows)

    @staticmethod
    def Aggregate(rows: list[dict]) -> Evaluation:
        """Eq. (5) and the metrics averaged over episode reports."""
        mean = lambda key: float(np.mean([float(r[key]) for r in rows]))  # noqa: E731
        return Evaluation(
            reward=mean("reward"),
            metrics={
                "t_insert_s": mean("insertion_time_s"),
                "collisions": mean("collisions"),
                "peak_force_N": mean("max_contact_force_N"),
                "sensor_force_N": mean("max_sensor_force_N"),
                "infeasible": float(np.mean([r["reason"].startswith("infeasible") for r in rows])),
                "failed": float(np.mean([not r["success"] for r in rows])),
                "attempts": mean("attempts"),
                "sim_time_s": mean("sim_time_s"),
            },
        )


def InfeasibleNominalInstance(scenario, seed: int, max_draws: int = 10000):
    """The first component instance drawn (reproducibly from seed) from the scenario's
    models whose perceived pose x* does not insert while some pose does: the paper's
    fine-tuning tasks. Un-insertable draws are skipped (they score the same whatever the
    parameters, and would only add noise to the reward)."""
    from drake_insert.cell.components import pin_tolerances_m, sample_instance
    from drake_insert.episode.tasks import Task

    delta = pin_tolerances_m(scenario.component, scenario.board)
    rng = np.random.default_rng(seed)
    for _ in range(max_draws):
        instance = sample_instance(scenario.component, scenario.defects, scenario.perception, scenario.instance, rng)
        task = Task.FromInstance(instance, scenario.component.nominal_pin_xy_m())
        if not task.feasible(np.zeros(2), delta) and task.insertable(delta):
            return instance
    raise ValueError(f"defects/perception: no instance in {max_draws} draws has an infeasible but insertable perceived pose")


def MakeObjective(group: str, scenario_file: str, overrides=(), num_tasks: int = 100, num_episodes: int = 1):
    """The paper's objective for a parameter group."""
    if group == "pim":
        return PimObjective(scenario_file, tuple(overrides), num_tasks=num_tasks)
    return EpisodeObjective(scenario_file, tuple(overrides), feasible=(group == "low"), num_episodes=num_episodes)
