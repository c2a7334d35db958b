"""The `drake-insert` command: simulate an insertion, run the benchmarks.

Bad input (a scenario field, an override, a file) ends with one line on stderr naming
the field and what is allowed, exit code 2, and no output file written.
"""

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from drake_insert.scenario import DEFAULT_SCENARIO, LoadScenario, ScenarioError

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2 (argparse's own convention too)."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message}\n")


def WriteJsonAtomically(path: str | Path, data: dict) -> None:
    """Writes JSON to a temporary file beside `path`, then renames it: never half-written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, prefix=f".{path.name}.", delete=False) as f:
        json.dump(data, f, indent=2, default=_json_default)
        f.write("\n")
        temp = f.name
    os.replace(temp, path)


def _json_default(value):
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default=str(DEFAULT_SCENARIO), help="scenario YAML file (default: %(default)s)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a scenario field, e.g. --set board.position_m=[0.6,0.2,0.1]")
    parser.add_argument("--seed", type=int, default=None, help="random seed of the component instance (default: the scenario's)")


def _check_output_path(path: str | None, option: str) -> None:
    if path is None:
        return
    parent = Path(path).resolve().parent
    if parent.exists() and not os.access(parent, os.W_OK):
        raise ScenarioError(f"{option}: cannot write into '{parent}'")


def _cmd_simulate(args) -> int:
    from drake_insert.scripted import RunScriptedInsertion

    _check_output_path(args.report, "--report")
    scenario = LoadScenario(args.scenario, args.set)
    report = RunScriptedInsertion(scenario, args.seed)
    _print_report(report)
    if args.report:
        WriteJsonAtomically(args.report, report)
    return 0


def _print_report(report: dict) -> None:
    keys = [k for k in report if not isinstance(report[k], (dict, list))]
    width = max(len(k) for k in keys)
    for key in keys:
        value = report[key]
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text}")


def _cmd_bench(args) -> int:
    _check_output_path(args.json, "--json")
    results = {}
    only = args.only
    if only in ("sim", "all"):
        from drake_insert.bench_sim import BenchSim

        results["sim"] = BenchSim(LoadScenario(args.scenario, args.set), repeats=args.repeats)
    for section, figures in results.items():
        print(f"[{section}]")
        for key, value in figures.items():
            print(f"  {key:<34} {value:.4g}" if isinstance(value, float) else f"  {key:<34} {value}")
    if args.json:
        flat = {k: v for figures in results.values() for k, v in figures.items()}
        WriteJsonAtomically(args.json, flat)
    return 0


def MakeParser() -> argparse.ArgumentParser:
    parser = _Parser(prog="drake-insert", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    simulate = sub.add_parser("simulate", help="simulate one insertion episode and print its report")
    _add_scenario_arguments(simulate)
    simulate.add_argument("--report", metavar="OUT.json", help="write the episode report as JSON")
    simulate.set_defaults(run=_cmd_simulate)

    bench = sub.add_parser("bench", help="benchmarks that print figures (medians, side-by-side ratios)")
    _add_scenario_arguments(bench)
    bench.add_argument("--only", choices=["sim", "all"], default="all")
    bench.add_argument("--repeats", type=int, default=3)
    bench.add_argument("--json", metavar="OUT.json", help="write the figures as JSON")
    bench.set_defaults(run=_cmd_bench)
    return parser


def main(argv=None) -> int:
    args = MakeParser().parse_args(argv)
    try:
        return args.run(args)
    except ScenarioError as e:
        print(f"drake-insert {args.command}: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"drake-insert {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
