"""The transfer tables of docs/TRANSFER.md from the saved runs in docs/figures: one row per
part and parameter set (default, transferred, family-learned, fine-tuned), PIM on the
geometric simulator beside the full-physics episodes, once with the give-up of the current
defaults (the evidence population) and once with the give-up before it; then one row per
part's fine-tune (its CMA-ES generations and the set it found). A run that is missing is a
dash.

    python tools/transfer_table.py [--figures docs/figures] [--json OUT.json]
"""

import argparse
import csv
import json
import math
import re
from pathlib import Path

from drake_insert.cell.parts import PartFootprint, PartNames

# "_ev": the same parameters with the give-up's Bayes factor from PIM's evidence population
# (pim.give_up_evidence_samples, the default since a01e099); the others ran the give-up before it.
# The first table: the current give-up; the second: the give-up before it.
SETS_EVIDENCE = ("default_ev", "transferred_ev", "family_ev", "finetuned_ev")
SETS_BEFORE = ("default", "transferred", "family", "finetuned")
LABEL = {
    "default_ev": "default",
    "transferred_ev": "transferred",
    "family_ev": "family-learned",
    "finetuned_ev": "fine-tuned",
    "default": "default",
    "transferred": "transferred",
    "family": "family-learned",
    "finetuned": "fine-tuned",
}
# `pim-bench --part all` runs (300 tasks per part), which take precedence over one part's run.
ALL_PARTS_PIM_BENCH = {
    "default_ev": "parts_pim_bench_contact_evidence.json",
    "transferred_ev": "transfer_pim_bench_transferred_evidence_all300.json",
    "family_ev": "transfer_pim_bench_family12x8_evidence_all300.json",
    "default": "parts_pim_bench_contact_bf0005.json",  # Table I defaults (docs/PARTS.md)
    "transferred": "transfer_pim_bench_transferred_all300.json",
    "family": "transfer_pim_bench_family12x8_all300.json",  # the 12 x 8 `pim` phase's set
}
# The file-name tag of each set's runs: transfer_episodes_TAG_PART.json, transfer_pim_bench_TAG_PART.json.
TAG = {
    "default_ev": "default_evidence",
    "transferred_ev": "transferred_evidence",
    "family_ev": "family12x8_evidence",
    "finetuned_ev": "finetuned_evidence",
    "default": "default",
    "transferred": "transferred",
    "family": "family12x8",
    "finetuned": "finetuned",
}
SEARCH = ("pim.num_samples", "pim.num_generations", "pim.population_size", "pim.num_elite")


def _read(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _rows(path: Path) -> list[dict] | None:
    if not path.is_file():
        return None
    with path.open() as f:
        return list(csv.DictReader(f))


def PimBenchRow(figures: Path, name: str, which: str) -> dict | None:
    """The pim policy's metrics of a part under a parameter set, with the task count."""
    if which in ALL_PARTS_PIM_BENCH and (data := _read(figures / ALL_PARTS_PIM_BENCH[which])) and name in data["parts"]:
        return dict(data["parts"][name]["pim"], tasks=data["tasks"])
    data = _read(figures / f"transfer_pim_bench_{TAG[which]}_{name}.json")
    if data is not None:
        return dict(data["policies"]["pim"], tasks=data["tasks"])
    return None


def EpisodesRow(figures: Path, name: str, which: str) -> dict | None:
    data = _read(figures / f"transfer_episodes_{TAG[which]}_{name}.json")
    return None if data is None else data["parts"][name]["summary"]


def InsertableTrainingTasks(name: str, num_tasks: int) -> int:
    """How many of a part's fine-tune tasks (PimObjective's fixed defective tasks) some pose
    inserts: only on those can a candidate's search change the reward beyond the attempts
    it spends before giving up."""
    from drake_insert.learning.objectives import PimObjective
    from drake_insert.scenario import DEFAULT_SCENARIO

    overrides = (f"component.footprint={PartFootprint(name)}",)
    _, delta, tasks = PimObjective(str(DEFAULT_SCENARIO), overrides, num_tasks=num_tasks).tasks()
    return sum(task.insertable(delta) for task in tasks)


def FineTuneRow(figures: Path, name: str) -> dict | None:
    """A part's fine-tune (`learn --group pim --part NAME --init`): its evaluations, the
    best and mean eq. (6) reward of its first and last generation, the spread of the
    rewards within a generation, and the PIM search it found."""
    generations = _rows(figures / f"transfer_finetuned_{name}_generations.csv")
    evaluations = _rows(figures / f"transfer_finetuned_{name}_evaluations.csv")
    if not generations or not evaluations:
        return None
    by_generation: dict[int, list[float]] = {}
    for r in evaluations:
        by_generation.setdefault(int(r["generation"]), []).append(float(r["reward"]))
    spread = [_std(v) for v in by_generation.values() if len(v) > 1]
    best = max(evaluations, key=lambda r: float(r["reward"]))
    run = figures / f"transfer_finetuned_{name}_run.yaml"  # the run's definition: its tasks per evaluation
    tasks = re.search(r"^tasks: (\d+)$", run.read_text(), re.M) if run.is_file() else None
    num_tasks = int(tasks.group(1)) if tasks else None
    return {
        "tasks_per_evaluation": num_tasks,
        "insertable_tasks": InsertableTrainingTasks(name, num_tasks) if num_tasks else None,
        "evaluations": len(evaluations),
        "generations": len(generations),
        "popsize": max(len(v) for v in by_generation.values()),
        "best_reward_first": float(generations[0]["best_reward"]),
        "best_reward_last": float(generations[-1]["best_reward"]),
        "mean_reward_first": float(generations[0]["mean_reward"]),
        "mean_reward_last": float(generations[-1]["mean_reward"]),
        "best_reward": float(best["reward"]),
        "best_generation": int(best["generation"]),
        "reward_std_within_generation_median": sorted(spread)[len(spread) // 2] if spread else math.nan,
        "evaluation_wall_time_s_median": _median([float(r["wall_time_s"]) for r in evaluations]),
        "evaluation_wall_time_s_total": sum(float(r["wall_time_s"]) for r in evaluations),
        "best_params": {k: int(float(best[k])) for k in SEARCH},
    }


def _std(values: list[float]) -> float:
    mean = sum(values) / len(values)
    return math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def _median(values: list[float]) -> float:
    s = sorted(values)
    return (s[(len(s) - 1) // 2] + s[len(s) // 2]) / 2


def _pct(v) -> str:
    return "–" if v is None or math.isnan(v) else f"{100 * v:.1f}"


def _num(v, f: str = ".2f") -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, f)


def Table(figures: Path, sets: tuple[str, ...]) -> tuple[str, dict]:
    lines = [
        "| part | parameters | insertable / tasks | success % (insertable) | false give-up % | attempts (success) "
        "| reward eq. (6) | episodes: success / insertable | attempts (success) | peak force N | time above 5 N s "
        "| undetected |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    out: dict = {}
    for name in PartNames():
        for which in sets:
            bench, episodes = PimBenchRow(figures, name, which), EpisodesRow(figures, name, which)
            out.setdefault(name, {})[which] = {"pim_bench": bench, "episodes": episodes}
            b = bench or {}
            e = episodes or {}
            physics = f"{e['successes_insertable']}/{e['insertable']}" if episodes else "–"
            lines.append(
                f"| {name} | {LABEL[which]} | {b.get('insertable_tasks', '–')} / {b.get('tasks', '–')} "
                f"| {_pct(b.get('success_rate'))} "
                f"| {_pct(b.get('false_give_up_rate'))} | {_num(b.get('mean_attempts_success'))} "
                f"| {_num(b.get('mean_reward_eq6'))} | {physics} "
                f"| {_num(e.get('mean_attempts_success'))} | {_num(e.get('peak_contact_force_N'))} "
                f"| {_num(e.get('time_above_5N_s_max'), '.3f')} | {e.get('collisions_undetected', '–')} |"
            )
    return "\n".join(lines), out


def FineTuneTable(figures: Path) -> tuple[str, dict]:
    lines = [
        "| part | evaluations (generations × popsize) | tasks per evaluation (insertable) | best reward gen. 0 "
        "| best reward last gen. | mean reward gen. 0 | mean reward last gen. | reward s.d. within a gen. (median) "
        "| evaluation s (median) | evaluations s (total) | best: Nsmp, Ngen, Npop, Nelite |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    out: dict = {}
    for name in PartNames():
        row = FineTuneRow(figures, name)
        if row is None:
            lines.append(f"| {name} |" + " – |" * 10)
            continue
        out[name] = row
        p = row["best_params"]
        insertable = "–" if row["insertable_tasks"] is None else row["insertable_tasks"]
        lines.append(
            f"| {name} | {row['evaluations']} ({row['generations']} × {row['popsize']}) "
            f"| {row['tasks_per_evaluation'] or '–'} ({insertable}) "
            f"| {row['best_reward_first']:.1f} | {row['best_reward_last']:.1f} "
            f"| {row['mean_reward_first']:.1f} | {row['mean_reward_last']:.1f} "
            f"| {_num(row['reward_std_within_generation_median'], '.1f')} | {row['evaluation_wall_time_s_median']:.1f} "
            f"| {row['evaluation_wall_time_s_total']:.0f} "
            f"| {', '.join(str(p[k]) for k in SEARCH)} (gen. {row['best_generation']}) |"
        )
    return "\n".join(lines), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", default="docs/figures")
    parser.add_argument("--json")
    args = parser.parse_args()
    text, data = Table(Path(args.figures), SETS_EVIDENCE)
    before_text, before_data = Table(Path(args.figures), SETS_BEFORE)
    fine_text, fine_data = FineTuneTable(Path(args.figures))
    print(text)
    print()
    print(before_text)
    print()
    print(fine_text)
    if args.json:
        tables = {"parts": data, "parts_give_up_before_evidence": before_data, "finetunes": fine_data}
        Path(args.json).write_text(json.dumps(tables, indent=2) + "\n")


if __name__ == "__main__":
    main()
