"""The transfer table of docs/TRANSFER.md from the saved runs in docs/figures: one row per
part and parameter set (default, transferred, family-learned, fine-tuned), PIM on the
geometric simulator beside the full-physics episodes. A run that is missing is a dash.

    python tools/transfer_table.py [--figures docs/figures] [--json OUT.json]
"""

import argparse
import json
import math
from pathlib import Path

from drake_insert.cell.parts import PartNames

SETS = ("default", "transferred", "family", "finetuned")
LABEL = {"default": "default", "transferred": "transferred", "family": "family-learned", "finetuned": "fine-tuned"}
# `pim-bench --part all` runs (300 tasks per part), which take precedence over one part's run.
ALL_PARTS_PIM_BENCH = {
    "default": "parts_pim_bench_contact_bf0005.json",  # Table I defaults (docs/PARTS.md)
    "transferred": "transfer_pim_bench_transferred_all300.json",
    "family": "transfer_pim_bench_family12x8_all300.json",  # the 12 x 8 `pim` phase's set
}


def _read(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def PimBenchRow(figures: Path, name: str, which: str) -> dict | None:
    """The pim policy's metrics of a part under a parameter set, with the task count."""
    if which in ALL_PARTS_PIM_BENCH and (data := _read(figures / ALL_PARTS_PIM_BENCH[which])) and name in data["parts"]:
        return dict(data["parts"][name]["pim"], tasks=data["tasks"])
    data = _read(figures / f"transfer_pim_bench_{which}_{name}.json")
    if data is not None:
        return dict(data["policies"]["pim"], tasks=data["tasks"])
    return None


def EpisodesRow(figures: Path, name: str, which: str) -> dict | None:
    data = _read(figures / f"transfer_episodes_{which}_{name}.json")
    return None if data is None else data["parts"][name]["summary"]


def Table(figures: Path) -> tuple[str, dict]:
    lines = [
        "| part | parameters | insertable / tasks | success % (insertable) | false give-up % | attempts (success) "
        "| episodes: success / insertable | attempts (success) | peak force N | time above 5 N s | undetected |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    out: dict = {}
    pct = lambda v: "–" if v is None or math.isnan(v) else f"{100 * v:.1f}"  # noqa: E731
    num = lambda v, f=".2f": "–" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, f)  # noqa: E731
    for name in PartNames():
        for which in SETS:
            bench, episodes = PimBenchRow(figures, name, which), EpisodesRow(figures, name, which)
            if bench is None and episodes is None:
                continue
            out.setdefault(name, {})[which] = {"pim_bench": bench, "episodes": episodes}
            b = bench or {}
            e = episodes or {}
            physics = f"{e['successes_insertable']}/{e['insertable']}" if episodes else "–"
            lines.append(
                f"| {name} | {LABEL[which]} | {b.get('insertable_tasks', '–')} / {b.get('tasks', '–')} "
                f"| {pct(b.get('success_rate'))} "
                f"| {pct(b.get('false_give_up_rate'))} | {num(b.get('mean_attempts_success'))} | {physics} "
                f"| {num(e.get('mean_attempts_success'))} | {num(e.get('peak_contact_force_N'))} "
                f"| {num(e.get('time_above_5N_s_max'), '.3f')} | {e.get('collisions_undetected', '–')} |"
            )
    return "\n".join(lines), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", default="docs/figures")
    parser.add_argument("--json")
    args = parser.parse_args()
    text, data = Table(Path(args.figures))
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":
    main()
