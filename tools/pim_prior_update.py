"""PIM with a misspecified prior Σ, with and without the online update (pim.prior_update):
the same task sequence (camera σ from the scenario, default 0.15 mm here) for PIM starting
from several Σ; reports the capped attempts (a failure counts max_trials + 1) over a window
of the sequence (default tasks 101-300) and the final Σ estimate.

    .venv/bin/python tools/pim_prior_update.py [--camera-mm 0.15] [--start-mm 0.05 0.3] [--tasks 300]
        [--window 100 300] [--seed 3] [--feedback contact] [--dof 0] [--json docs/figures/pim_prior_update.json]

--dof > 2 gives every PIM a Student t prior on the board error (pim.board_error_dof).
"""

import argparse
import dataclasses
import json
import sys

import numpy as np

from drake_insert.cell.components import tolerance_m
from drake_insert.common.files import WriteAtomically
from drake_insert.episode.tasks import RunTask, SampleTasks, TaskWrenchModel
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.factory import MakePolicy


def Run(
    scenario, sigma_m: float, update: str, feedback: str, num_tasks: int, seed: int, max_trials: int = 20, dof: float = 0.0
) -> dict:
    config = dataclasses.replace(
        scenario.pim, sigma_x_m=sigma_m, sigma_y_m=sigma_m, prior_update=update, feedback=feedback, board_error_dof=dof
    )
    delta = tolerance_m(scenario.component, scenario.board)
    model = TaskWrenchModel.FromComponent(config.contact, scenario.component, delta) if feedback == "contact" else None
    pim = MakePolicy("pim", scenario, config)
    tasks = SampleTasks(scenario, num_tasks, seed)
    capped, insertable = [], []
    for i, task in enumerate(tasks):
        task_seed = int(np.random.SeedSequence([seed, i]).generate_state(1)[0])
        r = RunTask(pim, task, delta, max_trials, task_seed, model)
        capped.append(r.attempts if r.success else max_trials + 1)
        insertable.append(task.insertable(delta))
    return {
        "start_sigma_m": sigma_m,
        "prior_update": update,
        "capped": capped,
        "insertable": insertable,
        "final_sigma_m": np.asarray(pim.sigma_xy_m).tolist(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camera-mm", type=float, default=0.15)
    parser.add_argument("--start-mm", type=float, nargs="+", default=[0.05, 0.3])
    parser.add_argument("--tasks", type=int, default=300)
    parser.add_argument("--window", type=int, nargs=2, default=[100, 300], help="0-based [first, end) tasks scored")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--feedback", choices=["binary", "contact"], default="contact")
    parser.add_argument("--dof", type=float, default=0.0, help="Student t prior's degrees of freedom (0: Gaussian)")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    lo, hi = args.window
    if not 0 <= lo < hi <= args.tasks:
        print("error: --window: expected 0 <= first < end <= --tasks", file=sys.stderr)
        sys.exit(2)
    camera = args.camera_mm * 1e-3
    scenario = LoadScenario(overrides=[f"perception.sigma_x_m={camera}", f"perception.sigma_y_m={camera}"])
    runs = [Run(scenario, camera, "none", args.feedback, args.tasks, args.seed, dof=args.dof)]
    for start in args.start_mm:
        for update in ("none", "online"):
            runs.append(Run(scenario, start * 1e-3, update, args.feedback, args.tasks, args.seed, dof=args.dof))
    reference = None
    print(f"| start Σ mm | prior_update | capped attempts, tasks {lo + 1}-{hi} (insertable) | vs true Σ | final Σ mm |")
    print("|---|---|---|---|---|")
    for run in runs:
        c = np.array(run["capped"][lo:hi], float)[np.array(run["insertable"][lo:hi])]
        run["window_capped_mean"] = float(c.mean())
        reference = reference or run["window_capped_mean"]
        run["vs_true_sigma"] = run["window_capped_mean"] / reference
        print(
            f"| {1e3 * run['start_sigma_m']:.2f} | {run['prior_update']} | {run['window_capped_mean']:.3f} "
            f"| {run['vs_true_sigma']:.3f} | {np.round(np.array(run['final_sigma_m']) * 1e3, 3).tolist()} |"
        )
    if args.json:
        out = {
            "camera_m": camera,
            "seed": args.seed,
            "feedback": args.feedback,
            "dof": args.dof,
            "window": [lo, hi],
            "runs": runs,
        }
        WriteAtomically(args.json, (json.dumps(out) + "\n").encode())


if __name__ == "__main__":
    main()
