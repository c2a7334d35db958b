"""The `drake-insert` command: simulate an insertion, run one on the robot, run the benchmarks.

Bad input (a scenario field, an override, a file, an argument) ends with one line on
stderr naming the field and what is allowed, exit code 2, before any work and with no
output file written. A failure to write the results (a full disk, no permission) is one
line too, exit code 1, after the results were printed on stdout. Ctrl-C: one line, 130.
"""

import argparse
import json
import os
import sys
from pathlib import Path

from drake_insert.common.arguments import EXIT_BAD_INPUT, OneLineArgumentParser
from drake_insert.common.files import NonRegularKind, OutputTarget, WriteAtomically
from drake_insert.common.validation import IsNetworkAddress, OneLine, ReadInputText, ScenarioError
from drake_insert.scenario import DEFAULT_SCENARIO, SCENARIOS_DIR, LoadScenario

EXIT_WRITE_FAILED = 1
EXIT_INTERRUPTED = 130
HARDWARE_SCENARIO = SCENARIOS_DIR / "hardware_ur10.yaml"
MESHCAT_WAIT_S = 60.0  # simulate --meshcat: how long to wait for a browser before starting


def _Integer(low: int):
    """An argparse type: an integer >= low (argparse prints `argument --x: value: ...`)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= {low}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value}: expected an integer >= {low}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def _Fraction(text: str) -> float:
    """An argparse type: a finite number in (0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a fraction in (0, 1]") from None
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text}: expected a fraction in (0, 1]")
    return value


def WriteJsonAtomically(path: str | Path, data: dict) -> None:
    """Writes `data` as JSON, never half-written (files.WriteAtomically)."""
    WriteAtomically(path, (json.dumps(data, indent=2, default=_json_default) + "\n").encode())


def _json_default(value):
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default=str(DEFAULT_SCENARIO), help="scenario YAML file (default: %(default)s)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a scenario field, e.g. --set board.position_m=[0.6,0.2,0.1]",
    )
    parser.add_argument(
        "--seed", type=_Integer(0), default=None, help="random seed of the component instance (default: the scenario's)"
    )


def _add_part_argument(parser: argparse.ArgumentParser, all_means: str = "") -> None:
    extra = f" (all: {all_means})" if all_means else ""
    parser.add_argument("--part", metavar="NAME", help=f"a library part (drake-insert parts){extra}")


def _part_overrides(args, part: str | None = None) -> list[str]:
    """The scenario overrides with --part NAME (or `part`) as component.footprint."""
    from drake_insert.cell.parts import PartFootprint

    name = part if part is not None else getattr(args, "part", None)
    if not name:
        return list(args.set)
    return [*args.set, f"component.footprint={PartFootprint(name)}"]


def _check_output_path(path: str | None, option: str) -> None:
    """Fails before any work if the output file could not be written at the end: it must be
    absent or a regular file (a symlink is followed to one), in a folder that can be made."""
    if path is None:
        return
    kind = NonRegularKind(path)
    if kind == "a folder":
        raise ScenarioError(f"{option}: '{path}' is a folder; expected a file path")
    if kind and kind != "under a file":
        raise ScenarioError(f"{option}: '{path}' is {kind}; expected a regular file (it is never replaced)")
    _check_output_folder(str(OutputTarget(path).parent), option)


def _check_output_folder(path: str, option: str) -> None:
    """Fails before any work if the output folder could not be made or written into."""
    folder = Path(path).resolve()
    if folder.exists() and not folder.is_dir():
        raise ScenarioError(f"{option}: '{path}' is a file; expected a folder")
    while not folder.exists():  # the folders still to be made go under the nearest existing one
        folder = folder.parent
    if not folder.is_dir():
        raise ScenarioError(f"{option}: cannot make a folder under the file '{folder}'")
    if not os.access(folder, os.W_OK):
        raise ScenarioError(f"{option}: cannot write into '{folder}'")


def _check_outputs_in_folder(folder: str, names, option: str) -> None:
    """The files a command writes into its output folder are regular files or absent."""
    _check_output_folder(folder, option)
    for name in names:
        _check_output_path(str(Path(folder) / name), option)


FIGURE_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp")


def _check_figure_path(path: str | None, option: str) -> None:
    """A figure path names a writable file whose extension matplotlib can write."""
    if path is None:
        return
    _check_output_path(path, option)
    extension = Path(path).suffix.lower().lstrip(".")
    if extension not in FIGURE_FORMATS:
        raise ScenarioError(f"{option}: '{path}': the extension must be one of {', '.join(FIGURE_FORMATS)}")


def _check_robot_address(address: str | None, option: str) -> None:
    if address is not None and not IsNetworkAddress(address):
        raise ScenarioError(f"{option}: {address!r}: an IPv4 address (e.g. 192.168.1.10) or a hostname")


def _check_ray_address(address: str | None) -> None:
    """`auto`, `HOST:PORT` or `ray://HOST:PORT` (what ray.init accepts), HOST as for a robot."""
    if address is None or address == "auto":
        return
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not (sep and IsNetworkAddress(host) and port.isdigit() and 1 <= int(port) <= 65535):
        raise ScenarioError(f"--ray-address: {address!r}: auto, HOST:PORT or ray://HOST:PORT (port in 1..65535)")


BENCH_METRICS = (
    "num_tasks",
    "success_rate",
    "mean_attempts_success",
    "mean_attempts_capped",
    "uninsertable_given_up_rate",
    "mean_attempts_to_give_up",
    "false_give_up_rate",
    "t_comp_median_s",
    "t_comp_p95_s",
)


def _load_bench_json(path: str) -> dict:
    """The policies of a `pim-bench --json` file, checked for the shape the report plots."""
    from drake_insert.systems.pim.factory import POLICY_NAMES

    text = ReadInputText(path, "--bench-json")
    try:
        data = json.loads(text)
    except ValueError as e:
        raise ScenarioError(f"--bench-json: '{path}' is not JSON ({e})") from None
    policies = data.get("policies") if isinstance(data, dict) else None
    if not isinstance(policies, dict) or not policies:
        raise ScenarioError(f"--bench-json: '{path}': expected an object with a non-empty 'policies' object (pim-bench --json)")
    for name, metrics in policies.items():
        if name not in POLICY_NAMES:
            raise ScenarioError(f"--bench-json: '{path}': policies.{name}: not a policy (allowed: {', '.join(POLICY_NAMES)})")
        if not isinstance(metrics, dict):
            raise ScenarioError(f"--bench-json: '{path}': policies.{name}: expected an object of metrics")
        for key in BENCH_METRICS:
            # NaN is pim-bench's "not defined" (e.g. the mean attempts to give up of a policy that never gives up).
            value = metrics.get(key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value in (float("inf"), float("-inf")):
                raise ScenarioError(f"--bench-json: '{path}': policies.{name}.{key}: {value!r}: expected a number (or NaN)")
        tasks = metrics["num_tasks"]
        if not (isinstance(tasks, int) and tasks >= 1):
            raise ScenarioError(f"--bench-json: '{path}': policies.{name}.num_tasks: {tasks!r}: expected an integer >= 1")
    return policies


def _load_params(path: str | None) -> dict:
    if path is None:
        return {}
    from drake_insert.parameters import LoadParams

    return LoadParams(path)


def _cmd_simulate(args) -> int:
    from drake_insert.episode.run import RunEpisode
    from drake_insert.parameters import ApplyParams

    _check_output_path(args.report, "--report")
    _check_output_path(args.record, "--record")
    _check_output_path(args.log, "--log")
    scenario = ApplyParams(LoadScenario(args.scenario, _part_overrides(args)), _load_params(args.params))
    meshcat = _StartMeshcat(args.meshcat, bool(args.record)) if args.meshcat or args.record else None
    result = RunEpisode(
        scenario, seed=args.seed, meshcat=meshcat, target_realtime_rate=1.0 if args.meshcat else 0.0, log_path=args.log
    )
    _print_report(result.report)
    if args.report:
        WriteJsonAtomically(args.report, result.report)
    if meshcat is not None:
        _FinishMeshcat(meshcat, args.meshcat, args.record)
    return 0


def _StartMeshcat(live: bool, record: bool):
    """Meshcat on localhost; when live, prints its URL and waits for a browser (at most
    MESHCAT_WAIT_S) so that the episode is seen from its start."""
    from drake_insert.systems.viz import MakeMeshcat, WaitForBrowser

    meshcat = MakeMeshcat()
    if live:
        print(f"meshcat: {meshcat.web_url()}", flush=True)
        if not WaitForBrowser(meshcat, MESHCAT_WAIT_S):
            print(f"meshcat: no browser connected within {MESHCAT_WAIT_S:g} s; running anyway", flush=True)
    if record:
        meshcat.StartRecording()
    return meshcat


def _FinishMeshcat(meshcat, live: bool, record_path: str | None) -> None:
    """Writes the recording to record_path (the live page gets it too, as a replay), and
    when live keeps serving the final scene until Enter (or the end of input)."""
    from drake_insert.systems.viz import WriteRecording

    if record_path:
        WriteRecording(meshcat, record_path)  # an OSError is one line, exit 1 (main)
    if live and sys.stdin is not None:
        print(f"meshcat: the scene stays at {meshcat.web_url()} until Enter", flush=True)
        sys.stdin.readline()


def _cmd_run(args) -> int:
    """One insertion on the robot (real time), or with --dry-run against the in-process fake
    robot (as fast as possible), with the same SIA/OCCT/policy diagram as `simulate`."""
    from drake_insert.cell.calibration import LoadDhCorrections
    from drake_insert.episode.run import RunEpisode
    from drake_insert.parameters import ApplyParams
    from drake_insert.stations.hardware import (
        ConnectRobot,
        MakeFakeUrBackend,
        MakeHardwareStation,
        NominalInstance,
    )

    _check_output_path(args.report, "--report")
    _check_output_path(args.log, "--log")
    _check_robot_address(args.robot_ip, "--robot-ip")
    scenario = ApplyParams(LoadScenario(args.scenario, args.set), _load_params(args.params))
    if args.calibration is not None:
        scenario.hardware.dh_corrections = LoadDhCorrections(args.calibration, "--calibration")
    if args.robot_ip is not None:
        scenario.hardware.ur_rtde.robot_ip = args.robot_ip
    if args.dry_run:
        backend = MakeFakeUrBackend(scenario)
    elif not scenario.hardware.ur_rtde.robot_ip:
        raise ScenarioError("--robot-ip: required (the robot's address), or --dry-run for the in-process fake robot")
    else:
        backend = ConnectRobot(scenario.hardware.ur_rtde)
    stations = []

    def factory(s, meshcat=None, instance=None):
        diagram, poses = MakeHardwareStation(s, meshcat, backend)
        stations.append(diagram)
        return diagram, poses

    try:
        result = RunEpisode(
            scenario,
            seed=args.seed,
            instance=NominalInstance(scenario),
            station_factory=factory,
            target_realtime_rate=None if args.dry_run else 1.0,
            log_path=args.log,
            log_wall_clock=True,
        )
    finally:
        backend.Stop()
    report = dict(result.report, backend="fake" if args.dry_run else "ur_rtde")
    # The driver's own record: cycle_period_p99_s, missed_cycles, force-mode transitions, residuals.
    report.update(stations[-1].GetSubsystemByName("ur_rtde_driver").RunSummary())
    if args.dry_run:
        report["fake_robot"] = backend.control.Record()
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
    if args.part and only != "sim":
        raise ScenarioError(f"--part: only with --only sim (the station's real-time factor), not --only {only}")
    scenario = LoadScenario(args.scenario, _part_overrides(args))
    if only in ("sim", "all"):
        from drake_insert.experiments.bench_sim import BenchSim

        part = _part_overrides(args)[len(args.set) :]
        results["sim"] = BenchSim(scenario, repeats=args.repeats, part_overrides=[*args.set, *part] if part else ())
    if only in ("occt", "all"):
        from drake_insert.experiments.bench_occt import BenchOcct

        results["occt"] = BenchOcct(scenario=scenario)
    if only in ("log", "all"):
        from drake_insert.experiments.bench_log import BenchLog

        results["log"] = BenchLog(scenario, repeats=max(args.repeats, 1))
    if only in ("gym", "all"):
        from drake_insert.experiments.bench_gym import BenchGym

        results["gym"] = BenchGym(scenario)
    if only in ("slm", "all"):
        from drake_insert.learning.bench import BenchSlm

        results["slm"] = BenchSlm()
    if only in ("occt-vs-diffik", "all"):
        from drake_insert.experiments.bench_occt_vs_diffik import BenchOcctVsDiffIk, FormatTable

        comparison = BenchOcctVsDiffIk(scenario)
        print("[occt-vs-diffik]")
        print(FormatTable(comparison))
        results["occt-vs-diffik"] = comparison
    for section, figures in results.items():
        if section == "occt-vs-diffik":
            figures = figures["compute"]
        print(f"[{section}]")
        for key, value in figures.items():
            print(f"  {key:<34} {value:.4g}" if isinstance(value, float) else f"  {key:<34} {value}")
    if args.json:
        flat = {k: v for section, figures in results.items() if section != "occt-vs-diffik" for k, v in figures.items()}
        if "occt-vs-diffik" in results:
            flat["occt_vs_diffik"] = results["occt-vs-diffik"]
        WriteJsonAtomically(args.json, flat)
    return 0


def _PimBenchPolicy(text: str) -> str:
    """An argparse type: a policy name, `all`, or `sb3:PATH` (an existing saved SB3 model)."""
    from drake_insert.systems.pim.factory import POLICY_NAMES

    if text in (*POLICY_NAMES, "all"):
        return text
    if text.startswith("sb3:"):
        path = Path(text.removeprefix("sb3:"))
        if path.suffix != ".zip" or not path.is_file():
            raise argparse.ArgumentTypeError(f"{text!r}: expected sb3:PATH with PATH an existing .zip (a saved SB3 model)")
        return text
    raise argparse.ArgumentTypeError(
        f"{text!r}: expected one of {', '.join(POLICY_NAMES)}, all, or sb3:PATH (a saved SB3 model .zip)"
    )


_PimBenchPolicy.__name__ = "policy"


def _Sb3Factories(policies: list[str]) -> dict:
    """The `sb3:PATH` policies' factories for RunPimBench (stable-baselines3 is the `rl` extra)."""
    names = [p for p in policies if p.startswith("sb3:")]
    if not names:
        return {}
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        raise ScenarioError(f"--policy: {names[0]}: needs stable-baselines3 (pip install -e '.[rl]')") from None
    from drake_insert.gym.sb3 import Sb3Policy

    def Factory(path: str):
        return lambda scenario: Sb3Policy(path, scenario)

    return {name: Factory(name.removeprefix("sb3:")) for name in names}


def _cmd_pim_bench(args) -> int:
    from drake_insert.experiments.pim_bench import FormatPimBench, RunPimBench
    from drake_insert.parameters import ApplyParams
    from drake_insert.systems.pim.factory import POLICY_NAMES

    _check_output_path(args.json, "--json")
    policies = list(POLICY_NAMES) if args.policy == "all" else [args.policy]
    args.factories = _Sb3Factories(policies)
    if args.family:
        return _pim_bench_family(args, policies)
    if args.part == "all":
        return _pim_bench_parts(args, policies)
    scenario = ApplyParams(LoadScenario(args.scenario, _part_overrides(args)), _load_params(args.params))
    feedback = args.feedback or scenario.pim.feedback
    results = RunPimBench(
        scenario,
        policies,
        args.tasks,
        args.seed if args.seed is not None else 0,
        scenario.pim,
        feedback=feedback,
        factories=args.factories,
    )
    print(FormatPimBench(results))
    if args.json:
        summary = {
            "tasks": args.tasks,
            "seed": args.seed or 0,
            "part": args.part or "",
            "feedback": feedback,
            "policies": results,
        }
        WriteJsonAtomically(args.json, summary)
    return 0


def _pim_bench_family(args, policies: list[str]) -> int:
    """pim-bench --family F.yaml: the policies on every variant of the family, one row each."""
    from drake_insert.experiments.pim_bench import FormatPimFamily, LoadFamily, RunPimBench
    from drake_insert.parameters import ApplyParams

    params = _load_params(args.params)
    family = LoadFamily(args.family)
    scenarios = {name: ApplyParams(LoadScenario(args.scenario, args.set + overrides), params) for name, overrides in family}
    out = {}
    seed = args.seed if args.seed is not None else 0
    for name, scenario in scenarios.items():  # every variant loads before any runs
        out[name] = RunPimBench(
            scenario, policies, args.tasks, seed, scenario.pim, feedback=args.feedback, factories=args.factories
        )
    print(FormatPimFamily(out))
    if args.json:
        WriteJsonAtomically(args.json, {"tasks": args.tasks, "seed": seed, "family": args.family, "variants": out})
    return 0


def _pim_bench_parts(args, policies: list[str]) -> int:
    """pim-bench --part all: every library part on its own tasks, one row per part and policy."""
    from drake_insert.cell.parts import PartNames
    from drake_insert.experiments.pim_bench import FormatPimBench, RunPimBench
    from drake_insert.parameters import ApplyParams

    params = _load_params(args.params)
    scenarios = {name: ApplyParams(LoadScenario(args.scenario, _part_overrides(args, name)), params) for name in PartNames()}
    out = {}
    for name, scenario in scenarios.items():  # every part loads before any runs
        seed = args.seed if args.seed is not None else 0
        results = RunPimBench(
            scenario, policies, args.tasks, seed, scenario.pim, feedback=args.feedback, factories=args.factories
        )
        out[name] = results
        lines = FormatPimBench({f"{name} {policy}": m for policy, m in results.items()}).splitlines()
        print("\n".join(lines if len(out) == 1 else lines[2:]), flush=True)
    if args.json:
        WriteJsonAtomically(args.json, {"tasks": args.tasks, "seed": args.seed or 0, "parts": out})
    return 0


def _cmd_parts(args) -> int:
    """The part library: pins, pegs, tolerances and body of every part."""
    from drake_insert.cell.components import pin_tolerances_m
    from drake_insert.cell.footprints import LoadPartSpec, PartYamlPath
    from drake_insert.cell.parts import PartFootprint, PartNames

    print("| part | pins | pegs | drills mm | delta min..max mm | body mm | description |")
    print("|---|---|---|---|---|---|---|")
    for name in PartNames():
        scenario = LoadScenario(DEFAULT_SCENARIO, [f"component.footprint={PartFootprint(name)}"])
        c, b = scenario.component, scenario.board
        delta = 1e3 * pin_tolerances_m(c, b)
        drills = ", ".join(f"{1e3 * d:g}" for d in sorted(set(b.hole_diameters_m)))
        body = " × ".join(f"{1e3 * v:.4g}" for v in c.body_size_m)
        description = LoadPartSpec(PartYamlPath(PartFootprint(name))).description
        pins, pegs = c.num_pins - len(c.pegs), len(c.pegs)
        print(f"| {name} | {pins} | {pegs} | {drills} | {delta.min():.3f}..{delta.max():.3f} | {body} | {description} |")
    return 0


# What learn writes into --out (learning.cmaes and learning.figures).
LEARN_FILES = (
    "run.yaml",
    "evaluations.csv",
    "generations.csv",
    "checkpoint.pkl",
    "best_params.yaml",
    "summary.yaml",
    "learning_curves.png",
    "parameter_correlation.png",
)


def _cmd_learn(args) -> int:
    from drake_insert.learning.cmaes import Learn, LearnConfig
    from drake_insert.learning.executors import MakeExecutor
    from drake_insert.learning.objectives import MakeObjective

    family = None
    if args.part == "all":
        from drake_insert.cell.parts import PartNames

        if args.group != "pim":
            raise ScenarioError(f"--part all: only with --group pim (the geometric objective), not --group {args.group}")
        family = tuple((name, tuple(_part_overrides(args, name))) for name in PartNames())
        for _, part_overrides in family:  # every part loads before any worker starts
            LoadScenario(args.scenario, part_overrides)
        overrides = list(args.set)
    else:
        overrides = _part_overrides(args)
    scenario = LoadScenario(args.scenario, overrides)  # fail fast on a bad scenario, before any worker starts
    _check_outputs_in_folder(args.out, LEARN_FILES, "--out")
    _check_ray_address(args.ray_address)
    initial = _load_params(args.init)
    if args.group == "pim":
        # The PIM phase learns the search with PIM's prior Σ at the camera's (the scenario's),
        # as in the paper (Sec. V-C2); Σ is tuned in the fine-tune (group all).
        prior = {"pim.sigma_x_m": scenario.pim.sigma_x_m, "pim.sigma_y_m": scenario.pim.sigma_y_m}
        initial = {**prior, **initial}
    config = LearnConfig(
        group=args.group,
        generations=args.generations,
        popsize=args.popsize,
        seed=args.seed if args.seed is not None else 0,
        initial_params=initial,
        fine_tune=bool(args.init) or args.group == "all",
        range_fraction=args.range_fraction,
    )
    if family is not None:
        from drake_insert.learning.objectives import PimFamilyObjective

        objective = PimFamilyObjective(family, args.scenario, num_tasks=args.tasks)
    else:
        objective = MakeObjective(args.group, args.scenario, overrides, num_tasks=args.tasks, num_episodes=args.episodes)
    args.interrupt_note = f"; the finished evaluations are kept in {args.out}/evaluations.csv (--resume continues)"
    executor = MakeExecutor(args.executor, args.workers, args.ray_address)  # started by its first map
    try:
        result = Learn(objective, config, args.out, executor=executor, resume=args.resume)
    except KeyboardInterrupt:
        executor.terminate()  # Ctrl-C: end the workers without waiting for their evaluations
        raise
    finally:
        executor.close()
    print(f"best reward {result.best_reward:.4g} (generation {result.best_generation}, candidate {result.best_index})")
    for name, value in result.best_params.items():
        print(f"  {name:<24} {value}")
    from drake_insert.learning.figures import PlotLearning

    PlotLearning(args.out)
    print(f"wrote {args.out}/evaluations.csv, generations.csv, best_params.yaml, figures")
    return 0


def _cmd_campaign(args) -> int:
    from drake_insert.experiments.campaign import CampaignInterrupted, PlotCampaign, RunCampaign
    from drake_insert.learning.executors import MakeExecutor

    _check_output_path(args.json, "--json")
    _check_figure_path(args.figure, "--figure")
    if args.log is not None:
        _check_output_folder(args.log, "--log")
    episode_log = args.episode_log or (str(Path(args.json).with_suffix(".jsonl")) if args.json else None)
    if args.resume and episode_log is None:
        raise ScenarioError("--resume: needs the episode log of the run to continue (--episode-log, or --json)")
    _check_output_path(episode_log, "--episode-log")
    if episode_log is not None:
        exists = Path(episode_log).exists()
        if args.resume and not exists:
            raise ScenarioError(f"--resume: '{episode_log}' does not exist; expected the episode log of the run to continue")
        if exists and not args.resume:
            raise ScenarioError(
                f"--episode-log: '{episode_log}' exists (a campaign's episodes); --resume continues it, or remove it"
            )
    overrides = _part_overrides(args)
    LoadScenario(args.scenario, overrides)  # fail fast on a bad scenario
    executor = MakeExecutor(args.executor, args.workers)
    kept = f" in {episode_log} (--resume continues)" if episode_log else ""
    try:
        summary, rows = RunCampaign(
            args.scenario,
            overrides,
            args.episodes,
            args.seed or 0,
            executor,
            log_dir=args.log,
            episode_log=episode_log,
            resume=args.resume,
        )
    except CampaignInterrupted as e:
        # The finished episodes count: their summary on stdout and in --json, marked partial.
        from drake_insert.experiments.campaign import Summarize

        args.interrupt_note = f"; {len(e.rows)} of {e.planned} episodes finished, kept{kept}"
        _write_campaign(args, Summarize(e.rows), e.rows, e.planned)
        if args.figure and e.rows:
            PlotCampaign(e.rows, args.figure)
        raise
    _write_campaign(args, summary, rows, args.episodes)
    if args.figure:
        PlotCampaign(rows, args.figure)
    return 0


def _write_campaign(args, summary: dict, rows: list, planned: int) -> None:
    """Prints the summary and writes --json (summary, every finished episode)."""
    summary = {**summary, "episodes_planned": planned, "complete": len(rows) == planned}
    for key, value in summary.items():
        print(f"{key:<36} {value:.4g}" if isinstance(value, float) else f"{key:<36} {value}")
    if args.json:
        WriteJsonAtomically(args.json, {"summary": summary, "episodes": rows})


def _cmd_episodes(args) -> int:
    """Full-physics episodes of a part (or every part) with fixed parameters."""
    from drake_insert.cell.parts import PartNames
    from drake_insert.experiments.part_episodes import RunPartEpisodes
    from drake_insert.learning.executors import MakeExecutor

    _check_output_path(args.json, "--json")
    params = _load_params(args.params)
    names = PartNames() if args.part == "all" else [args.part or ""]
    overrides = {name: _part_overrides(args, name or None) for name in names}
    for name in names:  # every part loads before any runs
        LoadScenario(args.scenario, overrides[name])
    seed = args.seed if args.seed is not None else 0
    out = {}
    for name in names:
        executor = MakeExecutor(args.executor, args.workers)
        summary, rows = RunPartEpisodes(
            args.scenario, overrides[name], params, args.episodes, seed, executor, insertable_only=args.insertable_only
        )
        out[name or "scenario"] = {"summary": summary, "episodes": rows}
        s = summary
        print(
            f"{name or 'scenario':<16} success {s['successes']}/{s['episodes']} (insertable {s['successes_insertable']}"
            f"/{s['insertable']})  attempts {s['mean_attempts_success']:.2f}  peak {s['peak_contact_force_N']:.2f} N"
            f"  above 5 N {s['time_above_5N_s_max']:.3f} s  collisions {s['collisions_detected']}/{s['collisions_occurred']}"
            f"  undetected {s['collisions_undetected']}  exceptions {s['uncaught_exceptions']}",
            flush=True,
        )
    if args.json:
        definition = {"scenario": args.scenario, "set": args.set, "params": args.params or "", "seed": seed}
        WriteJsonAtomically(args.json, {**definition, "insertable_only": args.insertable_only, "parts": out})
    return 0


def _cmd_log_summary(args) -> int:
    """Topics, message counts, duration, peak force and the SIA timeline of an MCAP log."""
    from drake_insert.systems.mcap_log import FormatLogSummary, SummarizeLog

    _check_output_path(args.json, "--json")
    if not Path(args.path).is_file():
        raise ScenarioError(f"path: '{args.path}' is not a file; expected an MCAP log (simulate --log)")
    try:
        summary = SummarizeLog(args.path)
    except ValueError as e:
        raise ScenarioError(f"path: {e}") from None
    print(FormatLogSummary(summary))
    if args.json:
        WriteJsonAtomically(args.json, summary)
    return 0


REPORT_FILES = ("fig5_pim_insertion.png", "pim_benchmark.png", "report.json")


def _cmd_report(args) -> int:
    """Runs the Fig. 5 episode and the PIM benchmark; writes the figures and report.json
    (the measured numbers beside the paper's) into --out. Fig. 4 is `fig4`."""
    from drake_insert.experiments.plots import MakeReport

    _check_outputs_in_folder(args.out, REPORT_FILES, "--out")
    bench = _load_bench_json(args.bench_json) if args.bench_json else None
    scenario = LoadScenario(args.scenario, args.set)
    numbers = MakeReport(scenario, args.out, bench, args.tasks, args.greedy_tasks, args.seed if args.seed is not None else 0)
    print(json.dumps({"fig5": numbers["fig5"]}, indent=1, default=_json_default))
    from drake_insert.experiments.pim_bench import FormatPimBench

    print(FormatPimBench(numbers["pim_benchmark"]))
    WriteJsonAtomically(Path(args.out) / "report.json", numbers)
    print(f"wrote {args.out}/fig5_pim_insertion.png, pim_benchmark.png, report.json")
    return 0


def _Epochs(text: str) -> list[int]:
    """An argparse type: comma-separated generation numbers, e.g. 0,3,6,9."""
    try:
        epochs = [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated generations, e.g. 0,3,6,9") from None
    if not epochs or min(epochs) < 0 or len(set(epochs)) != len(epochs):
        raise argparse.ArgumentTypeError(f"{text!r}: expected distinct generations >= 0")
    return epochs


def _cmd_fig4(args) -> int:
    """Fig. 4 from SLM epochs: the best low-phase params of --epochs generations of a learn
    run, and two PIM-guided runs with the last of them, each --repeats times."""
    from drake_insert.experiments.fig4 import Fig4PimRuns, Fig4Sets, Fig4Summary, PlotFig4, RunFig4
    from drake_insert.learning.executors import MakeExecutor

    _check_figure_path(args.figure, "--figure")
    _check_output_path(args.json, "--json")
    overrides = [*args.set, "occt.latency_model=recorded", f"ft_sensor.noise_std_N={args.noise_N}"]
    LoadScenario(args.scenario, overrides)  # fail fast on a bad scenario or noise level
    runs = Fig4Sets(args.generations, args.epochs)
    runs += Fig4PimRuns(runs[-1].params)
    executor = MakeExecutor(args.executor, args.workers)
    with executor:
        episodes = RunFig4(args.scenario, overrides, runs, args.repeats, args.seed or 0, executor)
    run_summaries = Fig4Summary(runs, episodes)
    summary = {
        "command": {
            "generations": args.generations,
            "epochs": args.epochs,
            "repeats": args.repeats,
            "noise_std_N": args.noise_N,
            "scenario": args.scenario,
            "overrides": overrides,
            "seed": args.seed or 0,
        },
        "horizontal_error_bound_m": 1e-4,
        "runs": run_summaries,
    }
    title = (
        f"Fig. 4: S (solid, {args.repeats} repeats) and SIA goals (dotted) relative to x*; generations "
        f"{','.join(map(str, args.epochs))} of {Path(args.generations).name} and two PIM-guided runs; "
        f"F/T noise {args.noise_N:g} N"
    )
    PlotFig4(episodes, args.figure, title)
    for label, run in run_summaries.items():
        print(
            f"{label:<24} success {run['all_succeeded']}  attempts {run['attempts']}  t_insert {run['insertion_time_s']}  "
            f"max horizontal {run['max_horizontal_tracking_error_m']:.2g} m  sensor F {run['max_sensor_force_N']:.3f} N"
        )
    if args.json:
        WriteJsonAtomically(args.json, summary)
    print(f"wrote {args.figure}" + (f", {args.json}" if args.json else ""))
    return 0


def MakeParser() -> argparse.ArgumentParser:
    from drake_insert.systems.pim.factory import POLICY_NAMES

    parser = OneLineArgumentParser(prog="drake-insert", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineArgumentParser)

    simulate = sub.add_parser("simulate", help="simulate one insertion episode and print its report")
    _add_scenario_arguments(simulate)
    _add_part_argument(simulate)
    simulate.add_argument("--params", metavar="PARAMS.yaml", help="Table I parameters (e.g. best_params.yaml from learn)")
    simulate.add_argument("--report", metavar="OUT.json", help="write the episode report as JSON")
    simulate.add_argument("--meshcat", action="store_true", help="serve Meshcat on localhost, print its URL, run in real time")
    simulate.add_argument("--record", metavar="OUT.html", help="write a self-contained Meshcat replay of the episode")
    simulate.add_argument("--log", metavar="OUT.mcap", help="write the episode as an MCAP log of ROS 2 messages (Foxglove)")
    simulate.set_defaults(run=_cmd_simulate)

    run = sub.add_parser("run", help="run one insertion on the UR10 over ur_rtde (or --dry-run against a fake robot)")
    _add_scenario_arguments(run)
    run.set_defaults(scenario=str(HARDWARE_SCENARIO))
    run.add_argument("--robot-ip", metavar="ADDRESS", help="the robot's address (default: hardware.ur_rtde.robot_ip)")
    run.add_argument("--dry-run", action="store_true", help="run against the in-process fake robot (no connection)")
    run.add_argument(
        "--calibration",
        metavar="FILE",
        help="the robot's DH corrections: its calibration.conf or a YAML of them (README: Hardware)",
    )
    run.add_argument("--params", metavar="PARAMS.yaml", help="Table I parameters (e.g. best_params.yaml from learn)")
    run.add_argument("--report", metavar="OUT.json", help="write the episode report as JSON")
    run.add_argument("--log", metavar="OUT.mcap", help="write the episode as an MCAP log of ROS 2 messages (Foxglove)")
    run.set_defaults(run=_cmd_run)

    bench = sub.add_parser("bench", help="benchmarks that print figures (medians, side-by-side ratios)")
    _add_scenario_arguments(bench)
    _add_part_argument(bench)
    bench.add_argument("--only", choices=["sim", "occt", "slm", "occt-vs-diffik", "log", "gym", "all"], default="all")
    bench.add_argument("--repeats", type=_Integer(1), default=3)
    bench.add_argument("--json", metavar="OUT.json", help="write the figures as JSON")
    bench.set_defaults(run=_cmd_bench)

    pim = sub.add_parser("pim-bench", help="PIM and its baselines on the geometric task simulator")
    _add_scenario_arguments(pim)
    _add_part_argument(pim, "every library part, one row each")
    pim.add_argument(
        "--policy",
        type=_PimBenchPolicy,
        default="all",
        help=f"{', '.join(POLICY_NAMES)}, all, or sb3:PATH (a saved Stable-Baselines3 model, the rl extra; docs/GYM.md)",
    )
    pim.add_argument("--tasks", type=_Integer(1), default=500)
    pim.add_argument("--params", metavar="PARAMS.yaml", help="Table I parameters (e.g. best_params.yaml from learn)")
    pim.add_argument("--json", metavar="OUT.json", help="write the metrics as JSON")
    pim.add_argument("--family", metavar="F.yaml", help="run every variant of a family file (e.g. scenarios/pim_family.yaml)")
    pim.add_argument(
        "--feedback",
        choices=["binary", "contact"],
        help="what a failure tells the policies: pass/fail, or also the collision's wrench (default: pim.feedback)",
    )
    pim.set_defaults(run=_cmd_pim_bench)

    learn = sub.add_parser("learn", help="SLM: CMA-ES over a Table I parameter group")
    _add_scenario_arguments(learn)
    _add_part_argument(learn, "the pim group over tasks spread over every library part")
    learn.add_argument("--group", choices=["low", "pim", "all"], required=True)
    learn.add_argument("--generations", type=_Integer(1), default=10)
    learn.add_argument("--popsize", type=_Integer(2), default=None)
    learn.add_argument("--executor", choices=["serial", "process", "ray"], default="process")
    learn.add_argument("--workers", type=_Integer(1), default=None, help="default: one per core")
    learn.add_argument("--ray-address", default=None, help="join an existing Ray cluster (default: start a local one)")
    learn.add_argument("--out", default="out/learn", help="run directory (default: %(default)s)")
    learn.add_argument("--resume", action="store_true", help="continue the run in --out")
    learn.add_argument("--init", metavar="PARAMS.yaml", help="start from these parameters (fine-tune mode)")
    learn.add_argument("--range-fraction", type=_Fraction, default=0.2, help="fine-tune box, fraction of each range")
    learn.add_argument(
        "--tasks", type=_Integer(1), default=100, help="pim group: tasks per evaluation (--part all: over all parts)"
    )
    learn.add_argument("--episodes", type=_Integer(1), default=1, help="low/all groups: episodes per evaluation")
    learn.set_defaults(run=_cmd_learn)

    campaign = sub.add_parser("campaign", help="randomized safety campaign of full-physics episodes with faults")
    _add_scenario_arguments(campaign)
    _add_part_argument(campaign)
    campaign.add_argument("--episodes", type=_Integer(1), default=200)
    campaign.add_argument("--executor", choices=["serial", "process", "ray"], default="process")
    campaign.add_argument("--workers", type=_Integer(1), default=None, help="default: one per core")
    campaign.add_argument("--json", metavar="OUT.json", help="write the summary and every episode as JSON")
    campaign.add_argument("--figure", metavar="OUT.png", help="write the force histograms")
    campaign.add_argument("--log", metavar="DIR", help="write each episode's MCAP log into DIR (seed_<seed>.mcap)")
    campaign.add_argument(
        "--episode-log",
        metavar="OUT.jsonl",
        help="append every finished episode there as it finishes (default with --json: OUT.jsonl beside it)",
    )
    campaign.add_argument(
        "--resume", action="store_true", help="continue the campaign in the episode log: run only the episodes it lacks"
    )
    campaign.set_defaults(run=_cmd_campaign)

    episodes = sub.add_parser("episodes", help="full-physics episodes of a part with fixed parameters (transfer)")
    _add_scenario_arguments(episodes)
    _add_part_argument(episodes, "every library part in turn")
    episodes.add_argument("--params", metavar="PARAMS.yaml", help="Table I parameters (e.g. best_params.yaml from learn)")
    episodes.add_argument("--episodes", type=_Integer(1), default=10, help="episodes per part (default: %(default)s)")
    episodes.add_argument(
        "--insertable-only", action="store_true", help="skip the instances that no pose inserts (counted in the summary)"
    )
    episodes.add_argument("--executor", choices=["serial", "process", "ray"], default="serial")
    episodes.add_argument("--workers", type=_Integer(1), default=None, help="default: one per core")
    episodes.add_argument("--json", metavar="OUT.json", help="write every part's summary and episodes as JSON")
    episodes.set_defaults(run=_cmd_episodes)

    log = sub.add_parser("log", help="read episode logs (MCAP) written with --log")
    log_sub = log.add_subparsers(dest="log_command", required=True, parser_class=OneLineArgumentParser)
    log_summary = log_sub.add_parser("summary", help="topics, counts, duration, peak force and SIA timeline of a log")
    log_summary.add_argument("path", metavar="LOG.mcap")
    log_summary.add_argument("--json", metavar="OUT.json", help="write the summary as JSON")
    log_summary.set_defaults(run=_cmd_log_summary)

    parts = sub.add_parser("parts", help="list the part library (models/parts) with pins, pegs, tolerances and body")
    parts.set_defaults(run=_cmd_parts)

    report = sub.add_parser("report", help="the paper's experiment figures (Fig. 5, PIM benchmark) as PNGs")
    _add_scenario_arguments(report)
    report.add_argument("--out", default="docs/figures", help="figure directory (default: %(default)s)")
    report.add_argument("--tasks", type=_Integer(1), default=200, help="PIM benchmark tasks (default: %(default)s)")
    report.add_argument(
        "--greedy-tasks", type=_Integer(1), default=20, help="of those, for the slow greedy reference (default: %(default)s)"
    )
    report.add_argument(
        "--bench-json", metavar="PIM_BENCH.json", help="use the results of `pim-bench --json` instead of running it"
    )
    report.set_defaults(run=_cmd_report)

    fig4 = sub.add_parser("fig4", help="Fig. 4 from SLM epochs: a low-phase run's generations and two PIM-guided runs")
    _add_scenario_arguments(fig4)
    fig4.add_argument("--generations", required=True, metavar="GENERATIONS.csv", help="a `learn --group low` generations.csv")
    fig4.add_argument("--epochs", type=_Epochs, default=[0, 3, 6, 9], help="generations to show (default: 0,3,6,9)")
    fig4.add_argument("--repeats", type=_Integer(1), default=3, help="episodes per set, seeds differ (default: %(default)s)")
    fig4.add_argument("--noise-N", type=float, default=0.1, help="F/T noise standard deviation, N (default: %(default)s)")
    fig4.add_argument("--executor", choices=["serial", "process"], default="process")
    fig4.add_argument("--workers", type=_Integer(1), default=None, help="default: one per core")
    fig4.add_argument("--figure", default="docs/figures/fig4_tracking.png", help="(default: %(default)s)")
    fig4.add_argument("--json", metavar="OUT.json", help="the runs' params and numbers")
    fig4.set_defaults(run=_cmd_fig4)
    return parser


def main(argv=None) -> int:
    args = MakeParser().parse_args(argv)
    try:
        return args.run(args)
    except ScenarioError as e:
        print(f"drake-insert {args.command}: {OneLine(str(e))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as e:  # writing the results failed (ENOSPC, EACCES, ...): they were printed first
        where = f" '{e.filename}'" if e.filename else ""
        print(OneLine(f"drake-insert {args.command}: cannot write{where}: {e.strerror or e}"), file=sys.stderr)
        return EXIT_WRITE_FAILED
    except KeyboardInterrupt:
        print(f"drake-insert {args.command}: interrupted{getattr(args, 'interrupt_note', '')}", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
