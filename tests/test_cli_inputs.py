"""The command line checks every input before any work (exit 2, one line) and writes its
outputs atomically to regular files only (a failed write: one line, exit 1, results on stdout)."""

import errno
import json
import os
import socket

import pytest

from drake_insert import cli
from drake_insert.cli import main
from drake_insert.common import files
from drake_insert.scenario import FAST_SCENARIO


@pytest.fixture
def no_work(monkeypatch):
    """Fails the test if a command gets as far as its work."""

    def work(*args, **kwargs):
        raise AssertionError("the command started its work")

    import drake_insert.episode.run as run
    import drake_insert.experiments.campaign as campaign
    import drake_insert.experiments.pim_bench as pim_bench
    import drake_insert.experiments.plots  # noqa: F401 -- binds the real RunEpisode before it is patched
    import drake_insert.learning.cmaes as cmaes

    for module, name in ((run, "RunEpisode"), (pim_bench, "RunPimBench"), (campaign, "RunCampaign"), (cmaes, "Learn")):
        monkeypatch.setattr(module, name, work)


def _refused(capsys, argv, *needles):
    code = None
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own errors
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, (code, err)
    for needle in needles:
        assert needle in err, err
    return err


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["simulate", "--seed", "-1"], "argument --seed: -1: expected an integer >= 0"),
        (["simulate", "--seed=-5"], "--seed: -5"),
        (["pim-bench", "--seed", "x"], "--seed: 'x'"),
        (["learn", "--group", "low", "--workers", "0"], "--workers: 0: expected an integer >= 1"),
        (["campaign", "--workers", "-2"], "--workers: -2"),
        (["learn", "--group", "low", "--episodes", "0"], "--episodes: 0"),
        (["learn", "--group", "pim", "--tasks", "0"], "--tasks: 0"),
        (["campaign", "--episodes", "0"], "--episodes: 0"),
        (["pim-bench", "--tasks", "0"], "--tasks: 0"),
        (["report", "--greedy-tasks", "0"], "--greedy-tasks: 0"),
        (["learn", "--group", "low", "--range-fraction", "nan"], "--range-fraction: nan"),
        (["learn", "--group", "low", "--popsize", "1"], "--popsize: 1"),
        (["bench", "--repeats", "0"], "--repeats: 0"),
    ],
)
def test_bad_numbers_are_refused_by_the_parser(capsys, no_work, argv, needle):
    _refused(capsys, argv, needle)


def test_a_bad_pim_bench_policy_is_refused_by_the_parser(capsys, no_work, tmp_path):
    _refused(capsys, ["pim-bench", "--policy", "nope"], "argument --policy: 'nope': expected one of pim, random", "sb3:PATH")
    _refused(
        capsys,
        ["pim-bench", "--policy", "sb3:missing.zip"],
        "--policy: 'sb3:missing.zip': expected sb3:PATH with PATH an existing .zip",
    )
    text = tmp_path / "model.txt"
    text.write_text("not a model")
    _refused(capsys, ["pim-bench", "--policy", f"sb3:{text}"], "an existing .zip")
    _refused(capsys, ["pim-bench", "--policy", f"sb3:{tmp_path}"], "an existing .zip")  # a folder


def test_an_sb3_policy_without_stable_baselines3_is_one_line(capsys, no_work, monkeypatch, tmp_path):
    import sys

    model = tmp_path / "model.zip"
    model.write_bytes(b"PK")
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails as if not installed
    _refused(capsys, ["pim-bench", "--policy", f"sb3:{model}"], f"--policy: sb3:{model}: needs stable-baselines3", "[rl]")


@pytest.mark.parametrize(
    "content, needle",
    [
        ("not json", "is not JSON"),
        ("[1, 2]", "non-empty 'policies' object"),
        ('{"tasks": 3}', "non-empty 'policies' object"),
        ('{"policies": {}}', "non-empty 'policies' object"),
        ('{"policies": {"bogus": {}}}', "policies.bogus: not a policy"),
        ('{"policies": {"pim": [1]}}', "policies.pim: expected an object"),
        ('{"policies": {"pim": {"num_tasks": 3}}}', "policies.pim.success_rate: None"),
        ('{"policies": {"pim": {"num_tasks": "3"}}}', "policies.pim.num_tasks: '3'"),
        ('{"policies": {"pim": {"num_tasks": Infinity}}}', "policies.pim.num_tasks: inf"),
        (
            json.dumps({"policies": {"random": {**{k: 1.0 for k in cli.BENCH_METRICS}, "num_tasks": 0}}}),
            "policies.random.num_tasks: 0: expected an integer >= 1",
        ),
    ],
)
def test_bench_json_of_the_wrong_shape_is_refused_before_work(capsys, no_work, tmp_path, content, needle):
    bench = tmp_path / "bench.json"
    bench.write_text(content)
    out = tmp_path / "report"
    _refused(capsys, ["report", "--bench-json", str(bench), "--out", str(out)], "--bench-json", needle)
    assert not out.exists()


def test_the_committed_pim_bench_json_is_accepted():
    from pathlib import Path

    policies = cli._load_bench_json(str(Path(__file__).resolve().parent.parent / "docs" / "figures" / "pim_bench.json"))
    assert set(policies) == {"pim", "random", "spiral", "greedy"} and policies["pim"]["num_tasks"] == 500


def test_bench_json_that_is_not_utf8_is_refused(capsys, no_work, tmp_path):
    bench = tmp_path / "bench.json"
    bench.write_bytes(b"\xff\xfe{")
    _refused(capsys, ["report", "--bench-json", str(bench), "--out", str(tmp_path / "r")], "--bench-json", "line 1 is not UTF-8")


def test_unsupported_figure_extension_is_refused_before_work(capsys, no_work, tmp_path):
    _refused(
        capsys,
        ["campaign", "--episodes", "1", "--json", str(tmp_path / "c.json"), "--figure", str(tmp_path / "f.xyz")],
        "--figure",
        "extension must be one of png",
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("address", ["999.1.1.1", "robot arm", "-x", ""])
def test_robot_address_is_checked_before_connecting(capsys, no_work, address):
    _refused(capsys, ["run", "--robot-ip", address], "--robot-ip")


@pytest.mark.parametrize("address", ["nohost", "h:0", "h:70000", "ray://a b:10001"])
def test_ray_address_is_checked_before_starting(capsys, no_work, tmp_path, address):
    _refused(
        capsys,
        ["learn", "--group", "pim", "--executor", "ray", "--ray-address", address, "--out", str(tmp_path / "l")],
        "--ray-address",
    )


def _special_files(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    sock_path = tmp_path / "sock"
    server = socket.socket(socket.AF_UNIX)
    server.bind(str(sock_path))
    return {"a FIFO": fifo, "a socket": sock_path, "a device": "/dev/null"}, server


@pytest.mark.parametrize(
    "command", [["simulate", "--report"], ["pim-bench", "--json"], ["campaign", "--json"], ["bench", "--json"]]
)
def test_a_device_fifo_or_socket_at_an_output_path_is_refused_before_work(capsys, no_work, tmp_path, command):
    special, server = _special_files(tmp_path)
    try:
        for kind, path in special.items():
            _refused(capsys, [*command, str(path)], f"is {kind}; expected a regular file")
        assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")
        assert os.stat(special["a FIFO"]).st_mode & 0o170000 == 0o010000  # still a FIFO
    finally:
        server.close()


def test_a_fifo_inside_an_output_folder_is_refused_before_work(capsys, no_work, tmp_path):
    out = tmp_path / "learn"
    out.mkdir()
    os.mkfifo(out / "evaluations.csv")
    _refused(capsys, ["learn", "--group", "pim", "--out", str(out)], "evaluations.csv' is a FIFO")


def test_write_atomically_refuses_what_is_not_a_regular_file(tmp_path):
    special, server = _special_files(tmp_path)
    try:
        for path in special.values():
            with pytest.raises(files.NotRegularFileError):
                files.WriteAtomically(path, b"x")
    finally:
        server.close()


def _pim_bench(tmp_path, out):
    return main(["pim-bench", "--scenario", str(FAST_SCENARIO), "--policy", "random", "--tasks", "3", "--json", str(out)])


def test_a_symlink_is_followed_to_its_regular_file(capsys, tmp_path):
    target = tmp_path / "results" / "bench.json"
    target.parent.mkdir()
    target.write_text("old\n")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    assert _pim_bench(tmp_path, link) == 0
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert json.loads(target.read_text())["tasks"] == 3
    assert sorted(p.name for p in target.parent.iterdir()) == ["bench.json"]  # no temporary left


@pytest.mark.parametrize(
    "where, error",
    [
        ("fsync", OSError(errno.ENOSPC, "No space left on device")),
        ("mkstemp", PermissionError(errno.EACCES, "Permission denied")),
    ],
)
def test_a_failed_write_is_one_line_exit_1_results_printed_and_the_old_file_intact(capsys, monkeypatch, tmp_path, where, error):
    out = tmp_path / "bench.json"
    out.write_text("the previous results\n")

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(files.os if where == "fsync" else files.tempfile, where if where == "fsync" else "mkstemp", fail)
    assert _pim_bench(tmp_path, out) == cli.EXIT_WRITE_FAILED
    captured = capsys.readouterr()
    assert "| random |" in captured.out  # the results are on stdout
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err
    assert f"cannot write '{out}': {error.strerror}" in captured.err
    assert out.read_text() == "the previous results\n" and sorted(p.name for p in tmp_path.iterdir()) == ["bench.json"]


@pytest.mark.parametrize("item", ["a\nb=1", "sia.\u2028x=1", "sia..x=1", "sia.collision threshold=1"])
def test_override_keys_with_control_characters_or_spaces_are_one_line(capsys, no_work, item):
    # Found by tests/test_fuzz_cli.py: a newline in a field name was echoed into the message.
    _refused(capsys, ["simulate", "--set", item], "--set")
