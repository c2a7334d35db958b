"""Geometric task simulator and the PIM standard benchmark (docs/CELL.md, "The PIM
standard benchmark"): no physics, an attempt succeeds iff every pin tip lies within delta of its
hole (components.feasible_offsets).

`RunPimBench(scenario, ["pim", "random", "spiral", "greedy"], num_tasks, seed)` runs every
policy on the same tasks and returns per-policy metrics; `FormatPimBench` prints them as
a table.
"""

import dataclasses
import math
import sys
from collections.abc import Callable, Mapping

import numpy as np

from drake_insert.cell.components import pin_tolerances_m
from drake_insert.episode.rewards import PimReward
from drake_insert.episode.tasks import RunTask, SampleTasks, TaskResult, TaskWrenchModel
from drake_insert.scenario import Scenario
from drake_insert.systems.pim.api import AdaptationPolicy
from drake_insert.systems.pim.config import PimConfig
from drake_insert.systems.pim.factory import MakePolicy


def Summarize(results: list[TaskResult], insertable: np.ndarray, max_trials: int) -> dict:
    """The benchmark metrics of one policy over the tasks (insertable: (n,) bool)."""
    ok = np.array([r.success for r in results])
    gave_up = np.array([r.gave_up for r in results])
    attempts = np.array([r.attempts for r in results], dtype=float)
    p_ins = np.array([r.insertable_probability for r in results], dtype=float)
    ins, non = insertable, ~insertable
    t = np.concatenate([r.t_comp_s for r in results])
    capped = np.where(ok, attempts, max_trials + 1)
    t_task = np.array([float(np.sum(r.t_comp_s)) for r in results])
    # Eq. (6) per task, the reward the `pim` learning phase maximizes (here over the
    # insertable tasks: a task that cannot be inserted scores -100 - 2L whatever PIM does).
    reward = np.array([PimReward(not r.success, r.attempts, t) for r, t in zip(results, t_task)])
    mean = lambda v: float(np.mean(v)) if len(v) else math.nan  # noqa: E731
    return {
        "num_tasks": len(results),
        "insertable_tasks": int(ins.sum()),
        "success_rate": mean(ok[ins]),
        "mean_attempts_success": mean(attempts[ok]),
        "mean_attempts_capped": mean(capped[ins]),
        "uninsertable_given_up_rate": mean(gave_up[non]),
        "mean_attempts_to_give_up": mean(attempts[non & gave_up]),
        "false_give_up_rate": mean(gave_up[ins]),
        "t_comp_median_s": float(np.median(t)),
        "t_comp_p95_s": float(np.percentile(t, 95)),
        "t_comp_per_task_s": mean(t_task[ins]),
        "mean_reward_eq6": mean(reward[ins]),
        # Fraction of insertable tasks inserted within k attempts, k = 1..max_trials: the
        # curve any give-up rule trades against (giving up after k failures discards
        # 1 - success_within_attempts[k - 1] of the insertable tasks).
        "success_within_attempts": [mean(ok[ins] & (attempts[ins] <= k)) for k in range(1, max_trials + 1)],
        # The policy's P(insertable) when it gave up (median over give-ups; nan if none or
        # if the policy has no estimate).
        "p_insertable_at_give_up_median": (
            float(np.median(p_ins[gave_up])) if gave_up.any() and np.isfinite(p_ins[gave_up]).any() else math.nan
        ),
    }


def RunPimBench(
    scenario: Scenario,
    policies: list[str],
    num_tasks: int,
    seed: int,
    pim_config: PimConfig | None = None,
    progress: bool = True,
    max_trials: int = 20,
    feedback: str | None = None,
    factories: Mapping[str, Callable[[Scenario], AdaptationPolicy]] | None = None,
) -> dict:
    """Runs the named policies (pim, random, spiral, greedy, or a name of `factories`, which
    make a policy for the scenario: e.g. `sb3:PATH`, gym/sb3.py) on the same num_tasks
    tasks and returns {policy name: metrics} (see Summarize). Task i uses policy seed
    (seed, i) for every policy. A progress bar goes to stderr when it is a terminal."""
    if num_tasks < 1:
        raise ValueError(f"num_tasks: {num_tasks} is not allowed; expected an integer >= 1")
    pim_config = pim_config or PimConfig()
    feedback = feedback or pim_config.feedback
    if feedback not in ("binary", "contact"):
        raise ValueError(f"feedback: {feedback!r} is not allowed; expected binary or contact")
    pim_config = dataclasses.replace(pim_config, feedback=feedback)
    delta_m = pin_tolerances_m(scenario.component, scenario.board)
    # contact: every failure comes with its simulated wrench (the baselines ignore it).
    wrench_model = None
    if feedback == "contact":
        wrench_model = TaskWrenchModel.FromComponent(pim_config.contact, scenario.component, delta_m)
    tasks = SampleTasks(scenario, num_tasks, seed)
    # With a board yaw error a task is insertable when some (x, y, theta) inserts; the
    # tasks some (x, y) inserts are counted too (translation_insertable_tasks).
    turn = scenario.perception.sigma_yaw_rad > 0 or bool(scenario.instance.perception_yaw_error_rad)
    insertable = np.array([task.insertable(delta_m, turn=turn) for task in tasks], dtype=bool)
    by_translation = np.array([task.insertable(delta_m) for task in tasks], dtype=bool) if turn else insertable
    task_seeds = [int(np.random.SeedSequence([seed, i]).generate_state(1)[0]) for i in range(num_tasks)]
    show = progress and sys.stderr.isatty()
    out = {}
    for name in policies:
        policy = factories[name](scenario) if factories and name in factories else MakePolicy(name, scenario, pim_config)
        results = []
        for i, (task, task_seed) in enumerate(zip(tasks, task_seeds)):
            results.append(RunTask(policy, task, delta_m, max_trials, task_seed, wrench_model))
            if show:
                _progress(name, i + 1, num_tasks)
        out[name] = Summarize(results, insertable, max_trials)
        if turn:
            out[name]["translation_insertable_tasks"] = int(by_translation.sum())
            ok = np.array([r.success for r in results])
            out[name]["success_rate_translation_insertable"] = (
                float(np.mean(ok[by_translation])) if by_translation.any() else math.nan
            )
    return out


def _progress(name: str, done: int, total: int, width: int = 30) -> None:
    filled = width * done // total
    sys.stderr.write(f"\r{name:>7} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def FormatPimBench(results: dict) -> str:
    """A markdown table of RunPimBench results (attempts, rates in %, times in ms); the
    reward column is nan for results saved before it existed."""
    header = (
        "| policy | success % | attempts (success) | attempts (capped) | give-up % (non-ins.) "
        "| attempts to give up | false give-up % | t median ms | t p95 ms | reward eq. (6) |"
    )
    rows = [header, "|" + "---|" * 10]
    for name, m in results.items():
        rows.append(
            f"| {name} | {100 * m['success_rate']:.1f} | {m['mean_attempts_success']:.2f} "
            f"| {m['mean_attempts_capped']:.2f} | {100 * m['uninsertable_given_up_rate']:.1f} "
            f"| {m['mean_attempts_to_give_up']:.2f} | {100 * m['false_give_up_rate']:.1f} "
            f"| {1e3 * m['t_comp_median_s']:.2f} | {1e3 * m['t_comp_p95_s']:.2f} | {m.get('mean_reward_eq6', math.nan):.2f} |"
        )
    return "\n".join(rows)


def LoadFamily(path: str) -> list[tuple[str, list[str]]]:
    """The variants of a family file: [(name, --set overrides)] (see scenarios/pim_family.yaml).
    Raises ScenarioError naming the field on a malformed file."""
    from pathlib import Path

    from drake_insert.common.validation import Check, LoadYaml

    data = LoadYaml(Path(path).read_text())
    Check(isinstance(data, dict) and isinstance(data.get("variants"), list), "family", path, "a mapping with a list `variants`")
    out = []
    for i, v in enumerate(data["variants"]):
        Check(isinstance(v, dict) and isinstance(v.get("name"), str), f"family.variants[{i}].name", v, "a string")
        overrides = v.get("set", [])
        Check(
            isinstance(overrides, list) and all(isinstance(o, str) and "=" in o for o in overrides),
            f"family.variants[{i}].set",
            overrides,
            "a list of FIELD=VALUE strings",
        )
        out.append((v["name"], list(overrides)))
    Check(len(out) > 0, "family.variants", data["variants"], "at least one variant")
    return out


def FormatPimFamily(results: dict) -> str:
    """One row per variant and policy (FormatPimBench's columns), then, per policy, the worst
    value of each column over the variants."""
    rows = {f"{variant} {policy}": m for variant, by_policy in results.items() for policy, m in by_policy.items()}
    table = FormatPimBench(rows).splitlines()
    policies = sorted({policy for by_policy in results.values() for policy in by_policy})
    for policy in policies:
        ms = [by_policy[policy] for by_policy in results.values() if policy in by_policy]
        worst = {
            "success_rate": min(m["success_rate"] for m in ms),
            "mean_attempts_success": max(m["mean_attempts_success"] for m in ms),
            "mean_attempts_capped": max(m["mean_attempts_capped"] for m in ms),
            "uninsertable_given_up_rate": min(
                (
                    m["uninsertable_given_up_rate"]
                    for m in ms
                    if m["uninsertable_given_up_rate"] == m["uninsertable_given_up_rate"]
                ),
                default=math.nan,
            ),
            "mean_attempts_to_give_up": max(
                (m["mean_attempts_to_give_up"] for m in ms if m["mean_attempts_to_give_up"] == m["mean_attempts_to_give_up"]),
                default=math.nan,
            ),
            "false_give_up_rate": max(m["false_give_up_rate"] for m in ms),
            "t_comp_median_s": max(m["t_comp_median_s"] for m in ms),
            "t_comp_p95_s": max(m["t_comp_p95_s"] for m in ms),
            "mean_reward_eq6": min(m.get("mean_reward_eq6", math.nan) for m in ms),
        }
        table.append(FormatPimBench({f"**worst {policy}**": worst}).splitlines()[2])
    return "\n".join(table)
