"""Issue #14's bent-pin test, measured: one pin of the paper socket bent by rho ~ U(delta,
2 delta) in a uniform direction, the board exact; the share of such tasks inserted within 5
attempts by contact and by pass/fail PIM, split by whether rho is within PIM's prior
(rho <= rho_max) or beyond it, beside the bound for any policy that does not observe the
bend's direction: even knowing rho and e, an attempt inserts for bend directions within
+-arcsin(delta / rho) only, so the 4 attempts after the first failure insert at most
E[min(1, 4 * 2 arcsin(delta / rho) / (2 pi))] of the tasks.

    .venv/bin/python tools/pim_bent_pin.py [--tasks 60] [--set KEY=VALUE ...] [--json OUT.json]
"""

import argparse
import dataclasses
import json
import sys

import numpy as np

from drake_insert.cell.components import tolerance_m
from drake_insert.common.files import WriteAtomically
from drake_insert.episode.tasks import RunTask, Task, TaskWrenchModel
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.factory import MakePolicy


def DirectionBlindBound(rho_over_delta: np.ndarray, attempts_after_first: int = 4) -> float:
    """The mean over rho of the best share of bend directions that attempts_after_first
    attempts can cover (each +-arcsin(delta / rho))."""
    cover = attempts_after_first * 2.0 * np.arcsin(1.0 / rho_over_delta) / (2.0 * np.pi)
    return float(np.mean(np.minimum(1.0, cover)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper_cell.yaml)")
    parser.add_argument("--set", nargs="*", default=[])
    parser.add_argument("--tasks", type=int, default=60)
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    if args.tasks < 1:
        print("error: --tasks: expected an integer >= 1", file=sys.stderr)
        sys.exit(2)
    s = LoadScenario(args.scenario, args.set)
    delta = tolerance_m(s.component, s.board)
    n_pins = s.component.num_pins
    model = TaskWrenchModel.FromComponent(s.pim.contact, s.component, delta)
    rho_max = s.defects.rho_max_m
    out: dict = {"tasks": args.tasks, "set": args.set, "rho_max_over_delta": rho_max / delta}
    for feedback in ("contact", "binary"):
        pim = MakePolicy("pim", s, dataclasses.replace(s.pim, feedback=feedback))
        rng = np.random.default_rng(7)  # the tasks of tests/test_contact_pim.py, then more
        inserted, rhos = [], []
        for i in range(args.tasks):
            d = np.zeros((n_pins, 2))
            rho = rng.uniform(1.0, 2.0) * delta
            angle = rng.uniform(0.0, 2.0 * np.pi)
            d[rng.integers(n_pins)] = rho * np.array([np.cos(angle), np.sin(angle)])
            wrench = model if feedback == "contact" else None
            inserted.append(RunTask(pim, Task(d, np.zeros(2)), delta, max_trials=5, seed=i, wrench_model=wrench).success)
            rhos.append(rho)
        ok, r = np.array(inserted), np.array(rhos)
        within = r <= rho_max
        out[feedback] = {
            "inserted_within_5": float(np.mean(ok)),
            "inserted_within_5_rho_in_prior": float(np.mean(ok[within])) if within.any() else float("nan"),
            "inserted_within_5_rho_beyond_prior": float(np.mean(ok[~within])) if (~within).any() else float("nan"),
            "tasks_rho_in_prior": int(within.sum()),
        }
    grid = np.linspace(1.0, 2.0, 100001)
    out["direction_blind_bound"] = DirectionBlindBound(grid)
    inside = grid[grid <= rho_max / delta]
    out["direction_blind_bound_rho_in_prior"] = DirectionBlindBound(inside) if len(inside) else float("nan")
    print(json.dumps(out, indent=1))
    if args.json:
        WriteAtomically(args.json, (json.dumps(out, indent=1) + "\n").encode())


if __name__ == "__main__":
    main()
