"""PIM's computation per proposal, pass/fail against contact feedback, measured side by side:
both policies run task by task on the same tasks in one process (task i with binary, then
with contact), so that the load of a shared machine falls on both alike. Prints the median
and p95 per proposal of each and their ratio. `--clock cpu` times each proposal with the
process's CPU time instead of the wall clock: on a loaded machine it leaves out the time the
process waits for a core (not the slowdown of the cores and caches that others share).
`--profile OUT.txt` runs each policy's proposals under cProfile and writes where their time
went (cumulative, the PIM functions first), e.g. for docs/figures/; the times printed are
then the profiler's, several times longer. `--variant KEY=VALUE ...` also times contact PIM
with those overrides, on the same tasks in the same run (e.g.
`--variant pim.give_up_evidence_samples=0`: without the evidence population).

    .venv/bin/python tools/pim_timing.py [--tasks 200] [--seed 11] [--set KEY=VALUE ...] [--clock wall|cpu]
        [--variant KEY=VALUE ...] [--json OUT.json] [--profile OUT.txt]
"""

import argparse
import cProfile
import dataclasses
import io
import json
import pstats
import sys
import time

import numpy as np

from drake_insert.cell.components import pin_tolerances_m
from drake_insert.common.files import WriteAtomically
from drake_insert.common.validation import ScenarioError
from drake_insert.episode.tasks import RunTask, SampleTasks, TaskWrenchModel
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.api import Proposal
from drake_insert.systems.pim.factory import MakePolicy


class _Timed:
    """A policy whose propose() is timed with `clock` (the times in `t_s`)."""

    def __init__(self, policy, clock, profile: cProfile.Profile | None = None):
        self._policy, self._clock, self.t_s, self.profile = policy, clock, [], profile

    def propose(self) -> Proposal:
        if self.profile is not None:
            self.profile.enable()
        start = self._clock()
        proposal = self._policy.propose()
        self.t_s.append(self._clock() - start)
        if self.profile is not None:
            self.profile.disable()
        return proposal

    def __getattr__(self, name):
        return getattr(self._policy, name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper_cell.yaml)")
    parser.add_argument("--set", nargs="*", default=[])
    parser.add_argument("--tasks", type=int, default=200)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="wall clock or process CPU time")
    parser.add_argument("--json", metavar="OUT.json")
    parser.add_argument("--profile", metavar="OUT.txt", help="profile the proposals (cProfile) into OUT.txt")
    parser.add_argument("--variant", nargs="*", default=[], help="also time contact PIM with these overrides")
    args = parser.parse_args()
    if args.tasks < 1:
        print("error: --tasks: expected an integer >= 1", file=sys.stderr)
        sys.exit(2)
    try:  # bad input: one line, before any work
        scenario = LoadScenario(args.scenario, args.set)
        variant = LoadScenario(args.scenario, args.set + args.variant).pim if args.variant else None
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    delta = pin_tolerances_m(scenario.component, scenario.board)
    clock = time.perf_counter if args.clock == "wall" else time.process_time
    configs = {f: dataclasses.replace(scenario.pim, feedback=f) for f in ("binary", "contact")}
    if variant is not None:
        configs["variant"] = dataclasses.replace(variant, feedback="contact")
    policies = {
        f: _Timed(MakePolicy("pim", scenario, config), clock, cProfile.Profile() if args.profile else None)
        for f, config in configs.items()
    }
    wrench = TaskWrenchModel.FromComponent(scenario.pim.contact, scenario.component, delta)
    times: dict[str, list[float]] = {f: [] for f in policies}
    tasks = SampleTasks(scenario, args.tasks, args.seed)
    for i, task in enumerate(tasks):
        task_seed = int(np.random.SeedSequence([args.seed, i]).generate_state(1)[0])  # as pim-bench
        for feedback, policy in policies.items():
            RunTask(policy, task, delta, 20, task_seed, None if feedback == "binary" else wrench)  # type: ignore[arg-type]
    for feedback, policy in policies.items():
        times[feedback] = policy.t_s
    out = {"tasks": args.tasks, "seed": args.seed, "set": args.set, "variant": args.variant, "clock": args.clock}
    for feedback, t in times.items():
        out[feedback] = {
            "proposals": len(t),
            "t_median_ms": 1e3 * float(np.median(t)),
            "t_p95_ms": 1e3 * float(np.percentile(t, 95)),
        }
        row = out[feedback]
        print(f"{feedback:>7}: {len(t)} proposals, median {row['t_median_ms']:.2f} ms, p95 {row['t_p95_ms']:.2f} ms")
    out["median_ratio_contact_over_binary"] = out["contact"]["t_median_ms"] / out["binary"]["t_median_ms"]
    print(f"contact / binary median: {out['median_ratio_contact_over_binary']:.2f}")
    if args.variant:
        out["median_ratio_contact_over_variant"] = out["contact"]["t_median_ms"] / out["variant"]["t_median_ms"]
        print(f"contact / variant ({' '.join(args.variant)}) median: {out['median_ratio_contact_over_variant']:.2f}")
    if args.json:
        WriteAtomically(args.json, (json.dumps(out, indent=1) + "\n").encode())
    if args.profile:
        WriteAtomically(args.profile, _ProfileReport(args, policies).encode())


def _ProfileReport(args: argparse.Namespace, policies: dict[str, _Timed]) -> str:
    """Each policy's cProfile statistics: PIM's own functions by cumulative time, then the
    30 functions of most internal time."""
    text = io.StringIO()
    text.write(f"tools/pim_timing.py --tasks {args.tasks} --seed {args.seed} --set {' '.join(args.set)} (cProfile)\n")
    for feedback, policy in policies.items():
        assert policy.profile is not None
        text.write(f"\n===== {feedback}: {len(policy.t_s)} proposals =====\n")
        stats = pstats.Stats(policy.profile, stream=text).strip_dirs()
        stats.sort_stats("cumulative").print_stats(r"(contact|search|posterior|contact_observation|components)\.py", 25)
        stats.sort_stats("tottime").print_stats(30)
    return text.getvalue()


if __name__ == "__main__":
    main()
