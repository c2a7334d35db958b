"""Audits contact PIM's give-ups: runs pim-bench's tasks with the defaults and, at every
give-up, re-estimates the Bayes factor from fresh, independent populations of --big
samples conditioned on the same history (failed poses and observations), with 30 more
sweeps. A running estimate far below the fresh ones is the estimator's error, not the
evidence's. Also prints the insertable share of the population and the Bayes factor at
the last proposals before the give-up. --class-prior-tasks N instead checks the class
prior: PIM's pi_I (ClassPrior, 100 000 draws) against the insertable share of N tasks
from the task generator, and InsertableMask against the tasks' own insertability test.

    .venv/bin/python tools/pim_give_up_audit.py [--part NAME] [--tasks 150] [--seed 11] [--big 4000] [--reps 2]
        [--class-prior-tasks N] [--json docs/figures/pim_give_up_audit.json]
"""

import argparse
import dataclasses
import json
import sys

import numpy as np

from drake_insert.cell.components import pin_tolerances_m
from drake_insert.cell.parts import PartFootprint
from drake_insert.common.files import WriteAtomically
from drake_insert.common.validation import ScenarioError
from drake_insert.episode.tasks import RunTask, SampleTasks, TaskWrenchModel
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.contact import InsertableMask
from drake_insert.systems.pim.factory import MakePolicy


def Audit(scenario, num_tasks: int, seed: int, big: int, reps: int) -> list[dict]:
    """One row per given-up task: insertable, attempts, the running Bayes factor and its
    last values, and the fresh populations' estimates."""
    delta = pin_tolerances_m(scenario.component, scenario.board)
    model = TaskWrenchModel.FromComponent(scenario.pim.contact, scenario.component, delta)
    pim = MakePolicy("pim", scenario, scenario.pim)
    tasks = SampleTasks(scenario, num_tasks, seed)
    rows = []
    for i, task in enumerate(tasks):
        task_seed = int(np.random.SeedSequence([seed, i]).generate_state(1)[0])  # as pim-bench
        trajectory: list[tuple[float, float]] = []
        propose = pim.propose

        def recorded(propose=propose, trajectory=trajectory):
            proposal = propose()
            post = pim.give_up_population
            trajectory.append((float(post.insertable_bayes_factor), float(np.mean(post.all_insertable))))
            return proposal

        pim.propose = recorded
        result = RunTask(pim, task, delta, 20, task_seed, model)
        del pim.propose
        if not result.gave_up:
            continue
        post = pim.give_up_population
        # The true hypothesis's history log-likelihood against the population's (-inf: a
        # failure or observation rules the truth out, a model mismatch).
        truth = float(post._log_lik(task.board_error_m[None], task.pin_offsets_m[None], post.failed_xy_m, post.observations)[0])
        fresh = []
        for rep in range(reps):
            rng = np.random.default_rng([seed, i, rep])
            other = dataclasses.replace(post, num_samples=big, observations=[], rejected=[])
            other.reset(rng)
            other.condition_contact(post.failed_xy_m.copy(), list(post.observations), rng)
            other._move(rng, 30)
            fresh.append(float(other.insertable_bayes_factor))
        rows.append(
            {
                "task": i,
                "insertable": bool(task.insertable(delta)),
                "attempts": result.attempts,
                "bayes_factor": float(post.insertable_bayes_factor),
                "last_bayes_factor_and_insertable_share": trajectory[-4:],
                "fresh_bayes_factor": fresh,
                "truth_log_lik": truth,
                "population_log_lik_median_max": [float(np.median(post.all_log_lik)), float(np.max(post.all_log_lik))],
            }
        )
        print(
            f"task {i}: {'insertable' if rows[-1]['insertable'] else 'non-insertable'}, given up after "
            f"{result.attempts}, B {rows[-1]['bayes_factor']:.4f}, fresh ({big} samples) "
            + ", ".join(f"{b:.4f}" for b in fresh)
            + f"; truth log-lik {truth:.1f} (population median {np.median(post.all_log_lik):.1f})",
            flush=True,
        )
    return rows


def CheckClassPrior(scenario, num_tasks: int, seed: int) -> dict:
    """PIM's class prior against the task generator's insertable share."""
    delta = pin_tolerances_m(scenario.component, scenario.board)
    pim = MakePolicy("pim", scenario, scenario.pim)
    tasks = SampleTasks(scenario, num_tasks, seed)
    truth = np.array([t.insertable(delta) for t in tasks])
    mask = InsertableMask(np.array([t.pin_offsets_m for t in tasks]), pim.posterior._delta_m)
    pi_i = float(np.exp(pim.posterior.log_prior_insertable))
    share = float(np.mean(truth))
    out = {
        "pi_insertable": pi_i,
        "tasks": num_tasks,
        "insertable_share": share,
        "binomial_se": float(np.sqrt(share * (1 - share) / num_tasks)),
        "mask_agrees": float(np.mean(mask == truth)),
        "population_insertable_at_reset": int(np.sum(pim.posterior.all_insertable)),
        "population_size": len(pim.posterior.all_insertable),
    }
    print(", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in out.items()), flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper_cell.yaml)")
    parser.add_argument("--set", nargs="*", default=[])
    parser.add_argument("--part", default=None, help="a library part (drake-insert parts)")
    parser.add_argument("--tasks", type=int, default=150)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--big", type=int, default=4000, help="samples of each fresh population")
    parser.add_argument("--reps", type=int, default=2, help="fresh populations per give-up")
    parser.add_argument("--class-prior-tasks", type=int, default=0, help="check the class prior on this many tasks")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    try:
        overrides = list(args.set) + ([f"component.footprint={PartFootprint(args.part)}"] if args.part else [])
        scenario = LoadScenario(args.scenario, overrides)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    if args.class_prior_tasks:
        check = CheckClassPrior(scenario, args.class_prior_tasks, args.seed)
        if args.json:
            WriteAtomically(args.json, (json.dumps({"part": args.part or "", "seed": args.seed, **check}) + "\n").encode())
        return
    rows = Audit(scenario, args.tasks, args.seed, args.big, args.reps)
    if args.json:
        out = {
            "part": args.part or "",
            "tasks": args.tasks,
            "seed": args.seed,
            "big": args.big,
            "set": args.set,
            "give_ups": rows,
        }
        WriteAtomically(args.json, (json.dumps(out) + "\n").encode())


if __name__ == "__main__":
    main()
