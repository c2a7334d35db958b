"""The give-up level of PIM, swept from one run: PIM runs with giving up disabled and
records its give-up statistic at every proposal; with a level L it would have given up at
its first proposal with the statistic < L, and everything before that is the same (the
check comes before any random draw of the proposal), so every level is evaluated exactly.

--feedback contact (default): contact PIM's Bayes factor for "insertable" against
pim.give_up_bayes_factor (--statistic bayes_factor, the default), or its P(insertable)
against pim.give_up_insertable_probability (--statistic p_insertable); the sweeps that
confirm a give-up run only at a give-up, so they are not in the swept levels. --feedback binary: pass/fail PIM's estimated success
probability of its proposal against pim.uninsertable_probability_threshold.

    .venv/bin/python tools/pim_give_up_levels.py [--tasks 500] [--seed 11] [--pool 5000] [--set KEY=VALUE ...]
        [--feedback contact|binary] [--statistic bayes_factor|p_insertable] [--json docs/figures/pim_give_up_levels.json]
"""

import argparse
import dataclasses
import json
import sys

import numpy as np

from drake_insert.cell.components import tolerance_m
from drake_insert.common.files import WriteAtomically
from drake_insert.common.validation import ScenarioError
from drake_insert.episode.tasks import SampleTasks, TaskWrenchModel
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.contact import ContactPimPolicy
from drake_insert.systems.pim.search import PimPolicy

LEVELS = {
    "contact": (0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5),  # P(insertable)
    "bayes_factor": (0.002, 0.005, 0.01, 0.02, 0.05, 0.1),  # contact PIM's Bayes factor
    "binary": (0.03, 0.035, 0.04, 0.05, 0.08, 0.1),  # P(success) of the proposal
}


def Trajectories(
    scenario, num_tasks: int, seed: int, max_trials: int = 20, pool: int = 0, feedback: str = "contact"
) -> list[dict]:
    """Per task: insertable, the give-up statistic at each proposal (key p_insertable:
    P(insertable) for contact PIM, the proposal's P(success) for pass/fail PIM; key
    bayes_factor: contact PIM's Bayes factor), and the attempt that inserted (0: none)."""
    delta = tolerance_m(scenario.component, scenario.board)
    if feedback == "contact":
        config = dataclasses.replace(
            scenario.pim,
            feedback="contact",
            give_up_insertable_probability=0.0,
            give_up_bayes_factor=0.0,
            give_up_evidence_start=1.0,  # every level exact: the evidence population from the first failure
        )
        pim = ContactPimPolicy(config, scenario.component, scenario.board, scenario.defects)
        model = TaskWrenchModel.FromComponent(config.contact, scenario.component, delta)
    else:
        config = dataclasses.replace(scenario.pim, feedback="binary", uninsertable_probability_threshold=0.0)
        pim = PimPolicy(config, scenario.component, scenario.board, scenario.defects)
        model = None
    out = []
    tasks = SampleTasks(scenario, max(pool, num_tasks), seed)
    if pool:  # the first num_tasks insertable tasks and every non-insertable one of the pool
        ins = [t.insertable(delta) for t in tasks]
        first = set([i for i, v in enumerate(ins) if v][:num_tasks])
        chosen = [i for i, v in enumerate(ins) if not v or i in first]
    else:
        chosen = list(range(len(tasks)))
    for i in chosen:
        task = tasks[i]
        task_seed = int(np.random.SeedSequence([seed, i]).generate_state(1)[0])  # as pim-bench
        pim.reset(task_seed)
        rng = np.random.default_rng([task_seed, 1])
        p_ins, bayes, inserted = [], [], 0
        for attempt in range(1, max_trials + 1):
            proposal = pim.propose()
            statistic = proposal.insertable_probability if model is not None else proposal.success_probability
            p_ins.append(float(statistic))
            if model is not None:
                bayes.append(float(pim.insertable_bayes_factor))
            if proposal.uninsertable:  # nothing explains the history
                break
            if task.feasible(proposal.xy_m, delta):
                inserted = attempt
                break
            pim.report_failure(proposal.xy_m, model.wrench(task, proposal.xy_m, rng) if model is not None else None)
        row = {"insertable": bool(task.insertable(delta)), "p_insertable": p_ins, "inserted_at": inserted}
        if model is not None:
            row["bayes_factor"] = bayes
        out.append(row)
    return out


def AtLevel(rows: list[dict], level: float, max_trials: int = 20, key: str = "p_insertable") -> dict:
    ins = np.array([r["insertable"] for r in rows])
    success, gave_up, attempts = [], [], []
    for r in rows:
        first = next((k for k, p in enumerate(r[key]) if not p >= level), None)  # 0-based proposal
        done = r["inserted_at"] if r["inserted_at"] else max_trials + 1
        if first is not None and first + 1 <= min(done, max_trials):
            success.append(False), gave_up.append(True), attempts.append(first)
        else:
            success.append(bool(r["inserted_at"])), gave_up.append(False), attempts.append(min(done, max_trials))
    success, gave_up, attempts = np.array(success), np.array(gave_up), np.array(attempts, float)
    mean = lambda v: float(np.mean(v)) if len(v) else float("nan")  # noqa: E731
    return {
        "level": level,
        "success_rate": mean(success[ins]),
        "mean_attempts_success": mean(attempts[success]),
        "mean_attempts_capped": mean(np.where(success, attempts, max_trials + 1)[ins]),
        "false_give_up_rate": mean(gave_up[ins]),
        "uninsertable_given_up_rate": mean(gave_up[~ins]),
        "mean_attempts_to_give_up": mean(attempts[~ins & gave_up]),
        "mean_attempts_non_insertable": mean(attempts[~ins]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper_cell.yaml)")
    parser.add_argument("--set", nargs="*", default=[])
    parser.add_argument("--tasks", type=int, default=500)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument(
        "--pool",
        type=int,
        default=0,
        help="sample this many tasks; keep the first --tasks insertable ones and every non-insertable one",
    )
    parser.add_argument("--feedback", choices=["contact", "binary"], default="contact")
    parser.add_argument("--statistic", choices=["bayes_factor", "p_insertable"], default="bayes_factor")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    if args.tasks < 1:
        print("error: --tasks: expected an integer >= 1", file=sys.stderr)
        sys.exit(2)
    try:
        scenario = LoadScenario(args.scenario, args.set)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    rows = Trajectories(scenario, args.tasks, args.seed, pool=args.pool, feedback=args.feedback)
    key = args.statistic if args.feedback == "contact" else "p_insertable"
    levels = LEVELS["bayes_factor" if key == "bayes_factor" else args.feedback]
    table = [AtLevel(rows, level, key=key) for level in levels]
    print("| level | success % | attempts (success) | capped | false give-up % | non-ins. given up % | attempts to give up |")
    print("|---|---|---|---|---|---|---|")
    for t in table:
        print(
            f"| {t['level']} | {100 * t['success_rate']:.1f} | {t['mean_attempts_success']:.2f} "
            f"| {t['mean_attempts_capped']:.2f} | {100 * t['false_give_up_rate']:.1f} "
            f"| {100 * t['uninsertable_given_up_rate']:.1f} | {t['mean_attempts_to_give_up']:.2f} |"
        )
    if args.json:
        out = {
            "tasks": args.tasks,
            "pool": args.pool,
            "seed": args.seed,
            "set": args.set,
            "feedback": args.feedback,
            "statistic": key,
            "levels": table,
            "trajectories": rows,
        }
        WriteAtomically(args.json, (json.dumps(out) + "\n").encode())


if __name__ == "__main__":
    main()
