"""A digest of everything contact PIM decides on a run of tasks: a SHA-256 over every
proposal (its pose, success and insertable probabilities, give-up) and, after each, the
arrays of its populations (board errors, pin offsets, history log-likelihoods, classes).
Equal digests before and after a change mean the change left PIM bit for bit as it was,
a stronger check than pim-bench's metrics (tools/pim_bench_same.py). The tasks are
pim-bench's (seed, task i, wrench noise of the stream (seed, i)).

    .venv/bin/python tools/pim_trace_digest.py [--tasks 60] [--seed 11] [--part NAME] [--set KEY=VALUE ...]
    PYTHONPATH=/tmp/pim_before .venv/bin/python /tmp/pim_before/tools/pim_trace_digest.py ...  # another tree
"""

import dataclasses
import hashlib
import sys

import numpy as np

from drake_insert.cell.components import pin_tolerances_m
from drake_insert.cell.parts import PartFootprint, PartNames
from drake_insert.common.arguments import OneLineArgumentParser
from drake_insert.common.validation import ScenarioError
from drake_insert.episode.tasks import RunTask, SampleTasks, TaskWrenchModel
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.api import Proposal
from drake_insert.systems.pim.factory import MakePolicy


def main() -> None:
    parser = OneLineArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=60)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--part", default=None, help="a library part (drake-insert parts)")
    parser.add_argument("--set", nargs="*", default=[])
    args = parser.parse_args()
    if args.tasks < 1:
        print("error: --tasks: expected an integer >= 1", file=sys.stderr)
        sys.exit(2)
    if args.part is not None and args.part not in PartNames():
        print(f"error: --part: unknown part '{args.part}' (drake-insert parts lists them)", file=sys.stderr)
        sys.exit(2)
    overrides = list(args.set) + ([f"component.footprint={PartFootprint(args.part)}"] if args.part else [])
    try:  # bad input: one line, before any work
        scenario = LoadScenario(None, overrides)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    delta = pin_tolerances_m(scenario.component, scenario.board)
    policy = MakePolicy("pim", scenario, dataclasses.replace(scenario.pim, feedback="contact"))
    digest = hashlib.sha256()
    count = 0
    propose = policy.propose

    def traced() -> Proposal:
        nonlocal count
        proposal = propose()
        count += 1
        digest.update(np.asarray(proposal.xy_m, float).tobytes() + repr(proposal).encode())
        populations = {id(p): p for p in (policy.posterior, getattr(policy, "evidence", policy.posterior))}
        for post in populations.values():
            for a in (post.all_e, post.all_d, post.all_log_lik, post.all_insertable):
                digest.update(np.ascontiguousarray(a).tobytes())
        return proposal

    policy.propose = traced  # type: ignore[method-assign]
    wrench = TaskWrenchModel.FromComponent(scenario.pim.contact, scenario.component, delta)
    for i, task in enumerate(SampleTasks(scenario, args.tasks, args.seed)):
        task_seed = int(np.random.SeedSequence([args.seed, i]).generate_state(1)[0])  # as pim-bench
        RunTask(policy, task, delta, 20, task_seed, wrench)
    print(f"{count} proposals {digest.hexdigest()}")


if __name__ == "__main__":
    main()
