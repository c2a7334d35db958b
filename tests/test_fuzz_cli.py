"""Fuzzing the command line (issue #20, item 5): generated scenarios, overrides and argument
lists, valid and invalid (NaN, inf, huge, negative, wrong type, unicode, special files), drive
`drake_insert.cli.main` in-process up to the point where work would start (parsing, loading,
validation, output-path checks). Each case is accepted (the work is reached: a stand-in
raises WorkStarted) or refused with exit code 2 and one line on stderr: never a traceback,
another exit code, a hang, or a file written. A few accepted `simulate` cases on the fast
cell are then simulated as short episodes that must end safely.

`make test` runs 600 cases with a fixed seed; `make fuzz` runs more with a fresh seed
(DRAKE_INSERT_FUZZ_EXAMPLES, DRAKE_INSERT_FUZZ_SEED)."""

import contextlib
import dataclasses
import io
import os
import signal
import stat
import tempfile
import typing
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st
from pydrake.multibody.plant import MultibodyPlantConfig

from drake_insert import cli
from drake_insert.episode.run import RunEpisode
from drake_insert.scenario import DEFAULT_SCENARIO, FAST_SCENARIO, Scenario

HARDWARE_SCENARIO = cli.HARDWARE_SCENARIO

EXAMPLES = int(os.environ.get("DRAKE_INSERT_FUZZ_EXAMPLES", "600"))
FUZZ_SEED = int(os.environ.get("DRAKE_INSERT_FUZZ_SEED", "20"))
CASE_TIMEOUT_S = 20  # parsing and validation take milliseconds: anything near this is a hang


class WorkStarted(BaseException):
    """Raised by the stand-ins of the functions where a command's work begins."""

    def __init__(self, what, args, kwargs):
        super().__init__(what)
        self.what, self.args_, self.kwargs = what, args, kwargs


WORK = [
    ("drake_insert.episode.run", "RunEpisode"),
    ("drake_insert.experiments.pim_bench", "RunPimBench"),
    ("drake_insert.experiments.campaign", "RunCampaign"),
    ("drake_insert.experiments.part_episodes", "RunPartEpisodes"),
    ("drake_insert.experiments.bench_sim", "BenchSim"),
    ("drake_insert.experiments.bench_occt", "BenchOcct"),
    ("drake_insert.experiments.plots", "MakeReport"),
    ("drake_insert.learning.cmaes", "Learn"),
    ("drake_insert.learning.bench", "BenchSlm"),
    ("drake_insert.stations.hardware", "ConnectRobot"),
    ("drake_insert.stations.hardware", "MakeFakeUrBackend"),
    ("drake_insert.cli", "_StartMeshcat"),
]


def _leaf_paths(schema, prefix="") -> list[str]:
    """Every scenario field, as an override key (`sia.collision_threshold_N`)."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        fields = [(f.name, hints[f.name]) for f in dataclasses.fields(schema)]
    else:
        fields = [(f.name, f.type) for f in schema.__fields__]
    paths = []
    for name, kind in fields:
        if dataclasses.is_dataclass(kind) or kind is MultibodyPlantConfig:
            paths += _leaf_paths(kind, f"{prefix}{name}.")
        else:
            paths.append(prefix + name)
    return paths


KEYS = _leaf_paths(Scenario)
SECTIONS = sorted({k.split(".")[0] for k in KEYS})

_numbers = st.one_of(
    st.integers(-(10**6), 10**6).map(str),
    st.floats(allow_nan=False, allow_infinity=False, width=32).map(repr),
    st.sampled_from(
        [
            "0",
            "-1",
            "1",
            "2",
            "0.004",
            "1e-3",
            "2.5e-4",
            "1e308",
            "1e999",
            "-1e999",
            "1e-320",
            ".nan",
            ".NaN",
            ".inf",
            "-.inf",
            "+.inf",
            "nan",
            "inf",
            "0x10",
            "1_000",
        ]
    ),
)
_odd = st.one_of(
    st.sampled_from(
        [
            "[]",
            "{}",
            "[1, 2]",
            "[0, 0, 0]",
            "[.nan, 0, 0]",
            "[1e9, 0, 0]",
            "true",
            "false",
            "null",
            "~",
            "''",
            "'x'",
            "é",
            "🤖",
            "[a, b",
            "{a: 1}",
            "&a 1",
            "*a",
            "!!python/object:os.system",
            "- 1",
            "192.168.1.10",
            "robot",
            "ur10.local",
            "hydroelastic",
            "point",
            "pim",
            "spiral",
            "raise",
        ]
    ),
    st.text(max_size=8),
)
_values = st.one_of(_numbers, _odd)
_keys = st.one_of(st.sampled_from(KEYS), st.sampled_from(SECTIONS), st.text(max_size=12), st.sampled_from(["a.b", ".", "x=y"]))
_overrides = st.lists(
    st.builds(lambda k, v: f"{k}={v}", _keys, _values) | st.sampled_from(["novalue", "=3", "plant={}"]), max_size=3
)
_ints = st.one_of(st.integers(-5, 50).map(str), st.sampled_from(["0", "-1", "1e3", "nan", "x", "", "٣", "99999999999999999999"]))


def _yaml_document(draw) -> str:
    """A scenario file: a mapping of some fields (mostly sane numbers), or YAML-ish text."""
    kind = draw(st.sampled_from(["fields", "fields", "fields", "text", "list"]))
    if kind == "text":
        return draw(st.text(max_size=60))
    if kind == "list":
        return "- 1\n- 2\n"
    data: dict = {}
    for key in draw(st.lists(st.sampled_from(KEYS), max_size=4)):
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                break
        else:
            node[parts[-1]] = yaml.safe_load(draw(_numbers)) if draw(st.booleans()) else draw(_odd)
    return yaml.safe_dump(data)


# Output paths, relative to the case's folder (prepared in _Prepare).
_outputs = st.sampled_from(
    [
        "out.json",
        "deep/er/out.json",
        "existing_dir",
        "fifo",
        "/dev/null",
        "a_file/x.json",
        "résultat.json",
        "link.json",
        "x.xyz",
        "x.png",
        "x.PDF",
        "",
    ]
)
_scenarios = st.sampled_from(
    ["fast", "fast", "fast", "default", "generated", "missing", "existing_dir", "/dev/zero", "fifo", "non_utf8", "hardware"]
)


@st.composite
def cases(draw):
    """(argv, scenario file text or None)."""
    command = draw(
        st.sampled_from(
            ["simulate", "simulate", "simulate", "run", "bench", "pim-bench", "learn", "campaign", "episodes", "report"]
        )
    )
    argv = [command]
    scenario = draw(_scenarios)
    document = _yaml_document(draw) if scenario == "generated" else None
    if scenario != "default" or draw(st.booleans()):
        argv += ["--scenario", scenario]
    for item in draw(_overrides):
        argv += ["--set", item]
    if draw(st.booleans()):
        argv += ["--seed", draw(_ints)]
    options = {
        "simulate": [("--report", _outputs), ("--record", _outputs), ("--params", st.sampled_from(["missing.yaml", "fifo"]))],
        "run": [("--dry-run", None), ("--robot-ip", _values), ("--report", _outputs)],
        "bench": [("--only", st.sampled_from(["sim", "occt", "slm", "all", "gpu"])), ("--repeats", _ints), ("--json", _outputs)],
        "pim-bench": [("--policy", st.sampled_from(["pim", "random", "all", "nope"])), ("--tasks", _ints), ("--json", _outputs)],
        "learn": [
            ("--group", st.sampled_from(["low", "pim", "all", "high"])),
            ("--generations", _ints),
            ("--popsize", _ints),
            ("--executor", st.sampled_from(["serial", "process", "ray", "gpu"])),
            ("--workers", _ints),
            ("--ray-address", st.sampled_from(["auto", "127.0.0.1:6379", "ray://h:10001", "h:0", "a b:1"])),
            ("--out", _outputs),
            ("--tasks", _ints),
            ("--episodes", _ints),
            ("--range-fraction", _numbers),
            ("--resume", None),
        ],
        "campaign": [
            ("--episodes", _ints),
            ("--workers", _ints),
            ("--executor", st.sampled_from(["serial", "process"])),
            ("--json", _outputs),
            ("--figure", _outputs),
            ("--episode-log", _outputs),
            ("--resume", None),
        ],
        "episodes": [
            ("--episodes", _ints),
            ("--part", st.sampled_from(["dip8_socket", "all", "nope"])),
            ("--params", st.sampled_from(["missing.yaml", "fifo"])),
            ("--insertable-only", None),
            ("--json", _outputs),
        ],
        "report": [
            ("--out", _outputs),
            ("--tasks", _ints),
            ("--greedy-tasks", _ints),
            ("--bench-json", st.sampled_from(["bench_ok.json", "bench_bad.json", "missing.json", "non_utf8"])),
        ],
    }[command]
    for option, values in draw(st.lists(st.sampled_from(options), max_size=4, unique_by=lambda o: o[0])):
        argv.append(option)
        if values is not None:
            argv.append(draw(values))
    if command == "learn" and "--group" not in argv:
        argv += ["--group", "pim"]
    if command == "learn" and "--out" not in argv:
        argv += ["--out", "learn_out"]
    if command == "report" and "--out" not in argv:
        argv += ["--out", "report_out"]
    return argv, document


BENCH_OK = {"policies": {"random": {k: 1.0 for k in cli.BENCH_METRICS}}}


def _Prepare(folder: Path, argv: list[str], document: str | None) -> list[str]:
    """The case's folder (special files included) and its argv with paths resolved."""
    (folder / "existing_dir").mkdir()
    (folder / "a_file").write_text("a file\n")
    os.mkfifo(folder / "fifo")
    (folder / "target.json").write_text("kept\n")
    (folder / "link.json").symlink_to(folder / "target.json")
    (folder / "non_utf8").write_bytes(b"sia:\n  max_failures: \xff\n")
    (folder / "bench_ok.json").write_text(yaml.safe_dump(BENCH_OK))
    (folder / "bench_bad.json").write_text('{"policies": {"pim": {"num_tasks": "many"}}}')
    if document is not None:
        (folder / "generated").write_text(document)
    special = {"fast": str(FAST_SCENARIO), "default": str(DEFAULT_SCENARIO), "hardware": str(HARDWARE_SCENARIO)}
    return [special.get(a, a) for a in argv]


def _Snapshot(folder: Path) -> dict:
    out = {}
    for root, dirs, names in os.walk(folder):
        for name in dirs + names:
            path = Path(root) / name
            st_ = os.lstat(path)
            out[str(path.relative_to(folder))] = (stat.S_IFMT(st_.st_mode), st_.st_size, st_.st_mtime_ns)
    return out


@contextlib.contextmanager
def _Deadline(seconds: int):
    def timeout(signum, frame):
        raise TimeoutError(f"a case took more than {seconds} s: a hang")

    previous = signal.signal(signal.SIGALRM, timeout)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _Stand_in(what):
    def work(*args, **kwargs):
        raise WorkStarted(what, args, kwargs)

    return work


def test_fuzzed_command_lines_are_accepted_or_refused_in_one_line(monkeypatch, tmp_path):
    import importlib

    # Import every module first: one that binds a work function by name at import (plots:
    # `from drake_insert.episode.run import RunEpisode`) must bind the real one, not the stand-in.
    modules = [importlib.import_module(module) for module, _ in WORK]
    importlib.import_module("drake_insert.experiments.plots")
    for module, (_, name) in zip(modules, WORK):
        monkeypatch.setattr(module, name, _Stand_in(name))
    counts = {"accepted": 0, "refused": 0}
    simulate_accepted = []
    start_dir = os.getcwd()

    @seed(FUZZ_SEED)
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        database=None,
        derandomize=False,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(case=cases())
    def run_case(case):
        argv, document = case
        folder = Path(tempfile.mkdtemp(dir=tmp_path))
        argv = _Prepare(folder, argv, document)
        before = _Snapshot(folder)
        stdout, stderr = io.StringIO(), io.StringIO()
        os.chdir(folder)
        try:
            with _Deadline(CASE_TIMEOUT_S), contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
                try:
                    code = cli.main(argv)
                except SystemExit as e:  # argparse
                    code = e.code
                except WorkStarted as work:
                    code = "work"
                    if work.what == "RunEpisode" and argv[0] == "simulate":
                        simulate_accepted.append(work.args_[0])
        finally:
            os.chdir(start_dir)
        err = stderr.getvalue()
        if code == "work":
            counts["accepted"] += 1
        else:
            counts["refused"] += 1
            assert code == 2, (argv, code, err)
            assert err.count("\n") == 1 and err.strip(), (argv, err)
        assert "Traceback" not in err, (argv, err)
        assert _Snapshot(folder) == before, argv  # nothing written, accepted or refused
        assert stat.S_ISCHR(os.stat("/dev/null").st_mode)

    run_case()
    assert counts["accepted"] + counts["refused"] >= min(EXAMPLES, 500), counts
    total = counts["accepted"] + counts["refused"]
    assert counts["accepted"] >= 0.05 * total and counts["refused"] >= 0.3 * total, counts
    # Accepted fast-cell `simulate` cases, simulated for real (3 s of sim time): they end
    # safely with SIA's check armed (no true collision undetected, forces in the limits).
    fast = [s for s in simulate_accepted if s.plant.contact_model == "point" and s.plant.time_step >= 0.004]
    assert len(fast) >= 3, len(fast)
    for scenario in fast[:3]:
        short = dataclasses.replace(scenario, episode=dataclasses.replace(scenario.episode, max_sim_time_s=3.0))
        report = RunEpisode(short, seed=1).report
        assert report["collisions_undetected"] == 0, report
        assert report["max_contact_force_N"] < 20.0 and report["longest_above_5N_s"] < 0.05, report
