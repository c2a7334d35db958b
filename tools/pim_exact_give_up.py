"""The give-up with an exact posterior: what the evidence itself allows, with no sampler error.

Two fixed banks of draws (e, d) from PIM's own prior model (TolerancePosterior's
ToleranceModel), one of insertable and one of non-insertable draws (plain prior draws
sorted into the two classes by contact.InsertableMask, so each bank holds exact draws of
its class). For a task, the posterior is the draws consistent with its history:

- binary (pass/fail): every failed pose is infeasible for the draw;
- which_pins (idealized contact): also, at every failed pose, the pins whose tips miss
  their holes are the observed ones. The prior is exchangeable in the pins (one delta,
  every pin bendable, no yaw), so a draw is counted under every relabelling of its pins:
  it is consistent iff the multiset of its pins' miss patterns (bit t: the pin missed at
  failure t) equals the observed multiset. A relabelling matches with probability
  prod_p n_p! / K! (n_p: the pins with pattern p), the same for every matching draw of
  either class, so it cancels in the Bayes factor and in every probability: the same
  posterior as with labelled pins, from many more of the bank's draws.

The policy is the greedy reference's maximizer (GreedyReferencePolicy: a 20 um grid, the
middle of the best plateau, the nominal pose unless beaten by 3 standard errors) over the
consistent insertable draws, its grid covering their feasible regions. The Bayes factor
after each failure is B = (consistent insertable / bank insertable) / (consistent
non-insertable / bank non-insertable). Tasks are SampleTasks(scenario, ., seed); the
policy never gives up during the run, and a level L gives up at the first failure with
B < L (before an insertion: on an insertable task, a false give-up), so every level is
evaluated from one run. The policy is deterministic and depends only on the history's
multiset of patterns (binary: on the number of failures), so histories are cached.

    .venv/bin/python tools/pim_exact_give_up.py --observation which_pins|binary [--tasks 300] [--seed 11]
        [--non-insertable-only 60] [--bank-insertable 1000000] [--bank-non-insertable 300000]
        [--bank-seed 0] [--scenario S.yaml] [--set KEY=VALUE ...] [--json OUT.json]

--non-insertable-only N: also run the first N non-insertable tasks of the same stream
(drawing tasks until N are found); the non-insertable columns then come from those N.
"""

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from drake_insert.cell.components import tolerance_m
from drake_insert.common.arguments import OneLineArgumentParser
from drake_insert.common.files import WriteAtomically
from drake_insert.common.validation import ScenarioError
from drake_insert.episode.tasks import SampleTasks, Task
from drake_insert.scenario import LoadScenario, Scenario
from drake_insert.systems.pim.contact import InsertableMask
from drake_insert.systems.pim.posterior import ToleranceModel, TolerancePosterior
from drake_insert.systems.pim.search import GreedyReferencePolicy

LEVELS = (0.002, 0.005, 0.01, 0.02, 0.05)
OBSERVATIONS = ("which_pins", "binary")
TARGET_ATTEMPTS = 8  # issue #14's "give up in <= 8 attempts"
FEW_DRAWS = 30  # fewer consistent non-insertable draws than this: the bank's resolution limit
MAX_TRIALS = 20


class Bank:
    """Class-conditional prior draws: tips (N, K, 2) float32 c = d - e with each draw's bent
    pins first, e (N, 2), the number of bent pins (N,), and the class (N,) (True:
    insertable); the first num_insertable rows are the insertable bank."""

    def __init__(
        self,
        model: ToleranceModel,
        num_insertable: int,
        num_non_insertable: int,
        seed: int,
        chunk: int = 500_000,
        max_draws: int = 400_000_000,
    ):
        rng = np.random.default_rng(seed)
        delta = float(np.max(model.delta_m))
        # Per class: (e, tips, number of bent pins) of each chunk, kept as float32 tips.
        parts: dict[bool, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {True: [], False: []}
        need = {True: num_insertable, False: num_non_insertable}
        self.num_prior_draws = 0
        while (need[True] > 0 or need[False] > 0) and self.num_prior_draws < max_draws:
            e, d = model.sample(chunk, rng)
            self.num_prior_draws += chunk
            ins = InsertableMask(d, delta)
            for cls in (True, False):
                rows = np.flatnonzero(ins == cls)[: max(0, need[cls])]
                if len(rows):
                    bent = (d[rows, :, 0] != 0.0) | (d[rows, :, 1] != 0.0)
                    order = np.argsort(~bent, axis=1, kind="stable")  # bent pins first
                    d_rows = np.take_along_axis(d[rows], order[..., None], axis=1)
                    parts[cls].append((e[rows], model.tip_offsets(e[rows], d_rows), bent.sum(axis=1)))
                    need[cls] -= len(rows)
        if need[True] > 0 or need[False] > 0:
            raise ValueError(f"Bank: fewer than the requested draws of a class in {max_draws} prior draws")
        chunks = parts[True] + parts[False]
        self.board_error_m = np.concatenate([p[0] for p in chunks])
        self.tips = np.concatenate([p[1] for p in chunks])
        self.num_bent = np.concatenate([p[2] for p in chunks])
        self.insertable = np.arange(len(self.tips)) < num_insertable
        self.num_insertable, self.num_non_insertable = num_insertable, num_non_insertable
        self.delta2 = model.delta2_per_pin(self.tips.shape[1], self.tips.dtype)

    def misses(self, index: np.ndarray, pose_m: np.ndarray, chunk: int = 1_000_000) -> np.ndarray:
        """(len(index), K) whether each pin tip of the draws misses its hole at the pose, in
        ToleranceModel.feasible's arithmetic (float32), so "no pin misses" is its feasible."""
        xy = np.asarray(pose_m, dtype=self.tips.dtype)
        out = np.empty((len(index), self.tips.shape[1]), bool)
        for start in range(0, len(index), chunk):
            c = self.tips[index[start : start + chunk]]
            dx, dy = xy[0] + c[..., 0], xy[1] + c[..., 1]
            out[start : start + chunk] = dx * dx + dy * dy > self.delta2
        return out

    def bayes_factor(self, index: np.ndarray) -> tuple[float, int, int]:
        """B = (consistent insertable / bank insertable) / (consistent non-insertable / bank
        non-insertable) of the consistent draws `index`, and the two counts."""
        n_ins = int(np.count_nonzero(self.insertable[index]))
        n_non = len(index) - n_ins
        p_ins, p_non = n_ins / self.num_insertable, n_non / self.num_non_insertable
        return (p_ins / p_non if p_non > 0 else (math.inf if p_ins > 0 else math.nan)), n_ins, n_non

    def bayes_factor_upper(self, n_ins: int, n_non: int) -> float:
        """A 95 % upper confidence bound of B from the counts: the one-sided 97.5 %
        Clopper-Pearson upper bound of P(history | insertable) over the 97.5 % lower bound of
        P(history | non-insertable) (inf when no non-insertable draw is left)."""
        if n_non == 0:
            return math.inf
        upper = float(scipy.stats.beta.ppf(0.975, n_ins + 1, self.num_insertable - n_ins))
        lower = float(scipy.stats.beta.ppf(0.025, n_non, self.num_non_insertable - n_non + 1))
        return upper / lower


@dataclass
class Node:
    """The posterior after one history: the consistent draws and (which_pins) their miss
    patterns (len(index), K) int32, the greedy proposal for it (None until asked; no pose
    if no insertable draw is left), and B with its counts."""

    index: np.ndarray
    patterns: np.ndarray | None
    bayes_factor: float
    num_insertable: int
    num_non_insertable: int
    proposal: tuple[np.ndarray, float] | None = None
    children: dict[tuple[int, ...], "Node"] = field(default_factory=dict)


class ExactGreedy:
    """The greedy reference policy on the bank's exact posterior, with a cache of the
    histories seen (the tree of nodes from the empty history)."""

    def __init__(self, scenario: Scenario, bank: Bank, observation: str, grid_spacing_m: float = 2e-5):
        self.bank, self.observation, self.spacing_m = bank, observation, grid_spacing_m
        self.delta_m = float(np.sqrt(bank.delta2[0]))
        config = dataclasses.replace(scenario.pim, uninsertable_probability_threshold=0.0)
        self.greedy = GreedyReferencePolicy(
            config, scenario.component, scenario.board, scenario.defects, num_samples=1, grid_spacing_m=grid_spacing_m
        )
        everything = np.arange(len(bank.insertable))
        k = bank.tips.shape[1]
        patterns = np.zeros((len(everything), k), np.int32) if observation == "which_pins" else None
        self.root = Node(everything, patterns, 1.0, bank.num_insertable, bank.num_non_insertable)
        self.num_proposals_computed = 0
        self.num_refined = 0  # grid refinements (no grid point fitted any draw)
        self.proposal_time_s = 0.0

    def propose(self, node: Node) -> tuple[np.ndarray, float] | None:
        """The greedy pose for the node's posterior and its P(success), or None if no
        insertable draw is consistent (the bank explains the history only as non-insertable)."""
        if node.proposal is not None or node.num_insertable == 0:
            return node.proposal
        start = time.perf_counter()
        ins = node.index[self.bank.insertable[node.index]]
        kp = min(self.bank.tips.shape[1], int(self.bank.num_bent[ins].max()) + 1)
        tips = self.bank.tips[ins, :kp]
        centres = -tips[:, 0].astype(float)  # every feasible pose is within delta of pin 0's hole
        post = self.greedy.posterior
        post.board_error_m, post.tip_offsets_m, post.exhausted = self.bank.board_error_m[ins], tips, False
        post.failed_xy_m = np.zeros((0, 2))
        # A draw whose feasible region holds no grid point (a near-empty intersection of
        # discs) is not fitted by any proposal on the grid: where no grid point fits any
        # draw, the grid is refined (to 1/16 of the spacing) rather than proposing a pose
        # that fits none of them. If even that grid fits none (a region below 1.25 um), the
        # pose fits no draw, its failure changes no count, and the task runs out its attempts
        # at a constant B (seen once, after B had fallen below every level).
        for refine in range(5):
            spacing = self.spacing_m / 2**refine
            lo = np.floor((centres.min(axis=0) - self.delta_m) / spacing) - 1
            hi = np.ceil((centres.max(axis=0) + self.delta_m) / spacing) + 1
            self.greedy.grid_spacing_m, self.greedy.grid_origin_m = spacing, lo * spacing
            self.greedy.grid_shape = (int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1)
            proposal = self.greedy.propose()
            if proposal.success_probability > 0:
                break
            self.num_refined += 1
        share = node.num_insertable / (node.num_insertable + node.num_non_insertable)
        node.proposal = (np.asarray(proposal.xy_m, float).copy(), float(proposal.success_probability) * share)
        self.num_proposals_computed += 1
        self.proposal_time_s += time.perf_counter() - start
        return node.proposal

    def child(self, node: Node, pose_m: np.ndarray, observed_patterns: np.ndarray, failures: int) -> Node:
        """The node after a failure at pose: observed_patterns (K,) the task's per-pin miss
        patterns including this failure (bit failures - 1); binary: only failures counts."""
        key = tuple(int(v) for v in np.sort(observed_patterns)) if self.observation == "which_pins" else (failures,)
        if key in node.children:
            return node.children[key]
        miss = self.bank.misses(node.index, pose_m)
        if self.observation == "which_pins":
            assert node.patterns is not None
            patterns = node.patterns | (miss.astype(np.int32) << np.int32(failures - 1))
            keep = np.all(np.sort(patterns, axis=1) == np.array(key, np.int32), axis=1)
            new_patterns: np.ndarray | None = patterns[keep]
        else:
            keep, new_patterns = np.any(miss, axis=1), None
        index = node.index[keep]
        b, n_ins, n_non = self.bank.bayes_factor(index)
        out = Node(index, new_patterns, b, n_ins, n_non)
        node.children[key] = out
        return out


def RunTask(policy: ExactGreedy, task: Task, delta_m: float) -> dict:
    """One task until insertion or MAX_TRIALS attempts, never giving up. Per failure: B and
    the consistent counts; inserted_at 0: not inserted; bank_exhausted: no insertable draw
    left to propose from (B = 0: every level gives up)."""
    node = policy.root
    observed = np.zeros(policy.bank.tips.shape[1], np.int32)
    row: dict = {"insertable": bool(task.insertable(delta_m)), "inserted_at": 0, "bank_exhausted": False}
    row.update(bayes_factor=[], bayes_factor_upper=[], num_insertable=[], num_non_insertable=[])
    for attempt in range(1, MAX_TRIALS + 1):
        proposal = policy.propose(node)
        if proposal is None:
            row["bank_exhausted"] = True
            break
        pose = proposal[0]
        if task.feasible(pose, delta_m):
            row["inserted_at"] = attempt
            break
        tip_errors = task.tip_errors_m(pose)
        miss = np.sum(tip_errors * tip_errors, axis=1) > delta_m * delta_m
        observed |= miss.astype(np.int32) << np.int32(attempt - 1)
        node = policy.child(node, pose, observed, attempt)
        row["bayes_factor"].append(node.bayes_factor)
        row["bayes_factor_upper"].append(policy.bank.bayes_factor_upper(node.num_insertable, node.num_non_insertable))
        row["num_insertable"].append(node.num_insertable)
        row["num_non_insertable"].append(node.num_non_insertable)
    return row


RULES = {"bayes_factor": "B", "bayes_factor_upper": "B's 95 % upper bound"}


def AtLevel(rows: list[dict], level: float, key: str) -> dict:
    """A level's give-ups: at the first failure k with rows' `key` (B, or its upper bound)
    below the level, if k < MAX_TRIALS and before the insertion (the proposal after k
    failures is where PIM checks). A run the bank cut short (no insertable draw left) and
    not given up counts as not inserted."""
    success, gave_up, attempts, left = [], [], [], []
    for r in rows:
        k = next((i + 1 for i, b in enumerate(r[key]) if not b >= level), None)
        done = r["inserted_at"] if r["inserted_at"] else MAX_TRIALS + 1
        if k is not None and k < min(done, MAX_TRIALS + 1) and k < MAX_TRIALS:
            success.append(False), gave_up.append(True), attempts.append(k)
            left.append((r["num_insertable"][k - 1], r["num_non_insertable"][k - 1]))
        else:
            success.append(bool(r["inserted_at"])), gave_up.append(False), attempts.append(min(done, MAX_TRIALS))
            left.append((-1, -1))
    return {"success": success, "gave_up": gave_up, "attempts": attempts, "left": left}


def Summary(rows_all: list[dict], rows_non: list[dict], level: float, key: str) -> dict:
    """The level's numbers for one rule: insertable columns over the insertable tasks of
    rows_all, non-insertable columns over rows_non."""
    ins_rows = [r for r in rows_all if r["insertable"]]
    a, b = AtLevel(ins_rows, level, key), AtLevel(rows_non, level, key)
    s, g, n = np.array(a["success"], bool), np.array(a["gave_up"], bool), np.array(a["attempts"], float)
    gn, nn = np.array(b["gave_up"], bool), np.array(b["attempts"], float)
    mean = lambda v: float(np.mean(v)) if len(v) else math.nan  # noqa: E731
    median = lambda v: float(np.median(v)) if len(v) else math.nan  # noqa: E731
    left_non = [x for x, gave in zip(b["left"], b["gave_up"]) if gave]
    left_ins = [x for x, gave in zip(a["left"], a["gave_up"]) if gave]
    return {
        "rule": key,
        "level": level,
        "insertable_tasks": len(ins_rows),
        "success_rate": mean(s),
        "mean_attempts_success": mean(n[s]),
        "mean_attempts_capped": mean(np.where(s, n, MAX_TRIALS + 1)),
        "false_give_up_rate": mean(g),
        "false_give_ups": int(g.sum()),
        "non_insertable_tasks": len(rows_non),
        "non_insertable_given_up_rate": mean(gn),
        "mean_attempts_to_give_up": mean(nn[gn]),
        "non_insertable_given_up_within_target_rate": mean(gn & (nn <= TARGET_ATTEMPTS)),
        "mean_attempts_non_insertable_capped": mean(nn),
        "at_give_up_median_consistent_insertable": median([x[0] for x in left_non]),
        "at_give_up_median_consistent_non_insertable": median([x[1] for x in left_non]),
        "give_ups_with_few_non_insertable_draws": sum(1 for x in left_non if x[1] < FEW_DRAWS),
        "false_give_up_consistent_counts": left_ins,
    }


def ChooseTasks(scenario: Scenario, num_tasks: int, num_non_insertable: int, seed: int, delta_m: float) -> tuple[list, list]:
    """(index, Task) of the first num_tasks tasks, and of the first num_non_insertable
    non-insertable ones (drawing more tasks of the same stream until found)."""
    n = max(num_tasks, 1)
    while True:
        tasks = SampleTasks(scenario, n, seed)
        non = [i for i, t in enumerate(tasks) if not t.insertable(delta_m)]
        if len(non) >= num_non_insertable or n > 10**6:
            break
        n *= 2
    first = [(i, tasks[i]) for i in range(num_tasks)]
    return first, [(i, tasks[i]) for i in non[:num_non_insertable]]


def Table(summaries: list[dict], observation: str) -> str:
    lines = [
        f"| observation | give up when | level | non-insertable given up within {MAX_TRIALS} "
        f"| within {TARGET_ATTEMPTS} | attempts to give up "
        "| false give-ups | success % | attempts (successes) | capped | consistent draws at the non-insertable "
        f"give-ups: median insertable / non-insertable; give-ups on < {FEW_DRAWS} non-insertable |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in summaries:
        lines.append(
            f"| {observation} | {RULES[t['rule']]} | {t['level']} | {100 * t['non_insertable_given_up_rate']:.1f} % "
            f"(of {t['non_insertable_tasks']}) | {100 * t['non_insertable_given_up_within_target_rate']:.1f} % "
            f"| {t['mean_attempts_to_give_up']:.2f} "
            f"| {100 * t['false_give_up_rate']:.1f} % ({t['false_give_ups']} of {t['insertable_tasks']}) "
            f"| {100 * t['success_rate']:.1f} | {t['mean_attempts_success']:.2f} | {t['mean_attempts_capped']:.2f} "
            f"| {t['at_give_up_median_consistent_insertable']:.0f} / {t['at_give_up_median_consistent_non_insertable']:.0f}; "
            f"{t['give_ups_with_few_non_insertable_draws']} |"
        )
    return "\n".join(lines)


def BayesFactorByFailures(rows: list[dict]) -> list[dict]:
    """Per number of failures k: over the tasks with at least k failures, the median B and
    the median consistent counts after the k-th (binary: one history, the same for all)."""
    out = []
    for k in range(1, MAX_TRIALS + 1):
        reached = [r for r in rows if len(r["bayes_factor"]) >= k]
        if not reached:
            break
        b = [r["bayes_factor"][k - 1] for r in reached]
        out.append(
            {
                "failures": k,
                "tasks": len(reached),
                "median_bayes_factor": float(np.median(np.nan_to_num(b, nan=0.0))),
                "median_consistent_insertable": float(np.median([r["num_insertable"][k - 1] for r in reached])),
                "median_consistent_non_insertable": float(np.median([r["num_non_insertable"][k - 1] for r in reached])),
            }
        )
    return out


def main() -> None:
    parser = OneLineArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--observation", default="which_pins", help="which_pins or binary")
    parser.add_argument("--scenario", default=None, help="scenario YAML (default: scenarios/paper_cell.yaml)")
    parser.add_argument("--set", nargs="*", default=[])
    parser.add_argument("--tasks", type=int, default=300)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--non-insertable-only", type=int, default=0, metavar="N")
    parser.add_argument("--bank-insertable", type=int, default=1_000_000)
    parser.add_argument("--bank-non-insertable", type=int, default=300_000)
    parser.add_argument("--bank-seed", type=int, default=0)
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    if args.observation not in OBSERVATIONS:
        parser.error(f"--observation: expected one of {', '.join(OBSERVATIONS)}, got {args.observation!r}")
    if args.tasks < 0 or args.non_insertable_only < 0 or args.tasks + args.non_insertable_only < 1:
        parser.error("--tasks, --non-insertable-only: expected integers >= 0, at least one of them >= 1")
    if args.bank_insertable < 1000 or args.bank_non_insertable < 100:
        parser.error("--bank-insertable, --bank-non-insertable: expected integers >= 1000 and >= 100")
    try:
        scenario = LoadScenario(args.scenario, args.set)
    except ScenarioError as e:
        parser.error(str(e))
    model = TolerancePosterior.FromConfig(scenario.pim, scenario.component, scenario.board, scenario.defects).model
    if not model.exchangeable or model.dof > 0:
        parser.error("scenario: expected exchangeable pins (one tolerance, every pin bendable, no yaw) and a Gaussian prior")
    delta = float(tolerance_m(scenario.component, scenario.board))
    start = time.perf_counter()
    bank = Bank(model, args.bank_insertable, args.bank_non_insertable, args.bank_seed)
    bank_time_s = time.perf_counter() - start
    policy = ExactGreedy(scenario, bank, args.observation)
    first, non_only = ChooseTasks(scenario, args.tasks, args.non_insertable_only, args.seed, delta)
    rows_by_index: dict[int, dict] = {}
    for i, task in first + non_only:
        if i not in rows_by_index:
            rows_by_index[i] = RunTask(policy, task, delta) | {"task": i}
    rows_all = [rows_by_index[i] for i, _ in first]
    rows_non = [rows_by_index[i] for i, _ in non_only] if non_only else [r for r in rows_all if not r["insertable"]]
    summaries = [Summary(rows_all, rows_non, level, key) for key in RULES for level in LEVELS]
    print(Table(summaries, args.observation))
    by_failures = BayesFactorByFailures(rows_non)
    print(
        "\nnon-insertable tasks after k failures, over those the bank follows that far: "
        "median B (median consistent insertable / non-insertable; tasks)"
    )
    print(
        "; ".join(
            f"{f['failures']}: {f['median_bayes_factor']:.3g} ({f['median_consistent_insertable']:.0f} / "
            f"{f['median_consistent_non_insertable']:.0f}; {f['tasks']} tasks)"
            for f in by_failures
        )
    )
    exhausted = sum(r["bank_exhausted"] for r in rows_all if r["insertable"])
    print(
        f"\nbank: {bank.num_insertable} insertable and {bank.num_non_insertable} non-insertable draws "
        f"(of {bank.num_prior_draws} prior draws, {bank_time_s:.0f} s); tasks: {len(rows_all)} of seed {args.seed} "
        f"({sum(r['insertable'] for r in rows_all)} insertable)"
        + (f" and the first {len(non_only)} non-insertable ones" if non_only else "")
        + f"; {policy.num_proposals_computed} proposals computed in {policy.proposal_time_s:.0f} s; "
        f"insertable tasks the bank cut short (no insertable draw left to propose from): {exhausted}"
    )
    if args.json:
        out = {
            "observation": args.observation,
            "tasks": args.tasks,
            "non_insertable_only": args.non_insertable_only,
            "seed": args.seed,
            "set": args.set,
            "bank_insertable": bank.num_insertable,
            "bank_non_insertable": bank.num_non_insertable,
            "bank_prior_draws": bank.num_prior_draws,
            "bank_seed": args.bank_seed,
            "max_trials": MAX_TRIALS,
            "levels": summaries,
            "non_insertable_by_failures": by_failures,
            "insertable_tasks_cut_short": exhausted,
            "grid_refinements": policy.num_refined,
            "trajectories": sorted(rows_by_index.values(), key=lambda r: r["task"]),
        }
        WriteAtomically(args.json, (json.dumps(out) + "\n").encode())


if __name__ == "__main__":
    main()
