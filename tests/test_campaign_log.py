"""The campaign's episode log (issue #20): every finished episode is on disk as it finishes,
Ctrl-C keeps them (one line, exit 130), --resume runs only the missing episodes, and a log
that does not belong to the run, or is corrupted, is a one-line error naming file and line."""

import json
import multiprocessing
import os
import re
import signal
import threading
import time

import pytest

import drake_insert.experiments.campaign as campaign
from drake_insert.cli import main
from drake_insert.common.validation import ScenarioError
from drake_insert.experiments.campaign import (
    CampaignHeader,
    CampaignInterrupted,
    CampaignSeeds,
    EpisodeLog,
    RunCampaign,
    Summarize,
)
from drake_insert.learning.executors import ProcessExecutor, SerialExecutor
from drake_insert.scenario import FAST_SCENARIO


def Row(seed: int, success: bool = True) -> dict:
    """An episode row as RunCase makes it (numbers of a short, safe episode)."""
    return {
        "seed": seed,
        "faults": [],
        "dynamics": {"friction_coefficient": 0.3},
        "uncaught_exception": "",
        "success": success,
        "reason": "",
        "insertable": True,
        "attempts": 1,
        "collisions_detected": 1,
        "collisions_occurred": 1,
        "collisions_undetected": 0,
        "collisions_unalarmed_within_tolerance": 0,
        "unalarmed_stretches": [],
        "max_contact_force_N": 2.5,
        "longest_above_5N_s": 0.0,
        "sim_time_s": 3.0,
        "wall_time_s": 1.0,
    }


class SlowRow:
    """A picklable stand-in episode for the process pool: 0.3 s of work per episode."""

    def __call__(self, seed: int) -> dict:
        time.sleep(0.3)
        return Row(seed)


class InterruptedAt:
    """A stand-in RunCase whose `at`-th call is Ctrl-C (counts the seeds it ran)."""

    def __init__(self, at: int | None, calls: list):
        self.at, self.calls = at, calls

    def __call__(self, seed: int) -> dict:
        if self.at is not None and len(self.calls) + 1 == self.at:
            raise KeyboardInterrupt
        self.calls.append(seed)
        return Row(seed)


def test_ctrl_c_in_the_loop_keeps_every_finished_episode_in_the_log(tmp_path):
    log = tmp_path / "c.jsonl"
    calls: list = []
    with pytest.raises(CampaignInterrupted) as caught:
        RunCampaign(str(FAST_SCENARIO), [], 6, 1, SerialExecutor(), episode_log=log, run=InterruptedAt(4, calls))
    assert [r["seed"] for r in caught.value.rows] == CampaignSeeds(1, 6)[:3] and caught.value.planned == 6
    lines = log.read_text().splitlines()
    assert json.loads(lines[0]) == CampaignHeader(str(FAST_SCENARIO), [], 1)
    assert [json.loads(line)["index"] for line in lines[1:]] == [0, 1, 2]
    # --resume runs the three missing episodes only; the rows come back in episode order.
    summary, rows = RunCampaign(
        str(FAST_SCENARIO), [], 6, 1, SerialExecutor(), episode_log=log, resume=True, run=InterruptedAt(None, calls)
    )
    assert calls == CampaignSeeds(1, 6) and [r["seed"] for r in rows] == CampaignSeeds(1, 6)
    assert summary["episodes"] == 6 and summary["successes"] == 6 and summary["collisions_detected"] == 6
    assert len(log.read_text().splitlines()) == 7


def test_a_longer_campaign_with_the_same_seed_extends_a_shorter_one(tmp_path):
    log = tmp_path / "c.jsonl"
    RunCampaign(str(FAST_SCENARIO), [], 2, 5, SerialExecutor(), episode_log=log, run=InterruptedAt(None, []))
    calls: list = []
    _, rows = RunCampaign(
        str(FAST_SCENARIO), [], 4, 5, SerialExecutor(), episode_log=log, resume=True, run=InterruptedAt(None, calls)
    )
    assert calls == CampaignSeeds(5, 4)[2:] and CampaignSeeds(5, 4)[:2] == CampaignSeeds(5, 2)
    assert len(rows) == 4


def _sigint_after_rows(log, rows: int, timeout_s: float = 120.0) -> threading.Thread:
    """Sends this process SIGINT (a terminal's Ctrl-C) once the log holds `rows` episodes."""

    def watch():
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if log.exists() and log.read_text().count("\n") >= rows + 1:
                break
            time.sleep(0.02)
        os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@pytest.mark.slow  # starting a spawn pool takes ~10 s (no physics: stand-in episodes)
def test_sigint_during_a_process_pool_run_stops_the_workers_and_keeps_the_finished_episodes(tmp_path):
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("SIGINT is not Python's KeyboardInterrupt in this process")
    log = tmp_path / "c.jsonl"
    executor = ProcessExecutor(2)
    thread = _sigint_after_rows(log, 3)
    with pytest.raises(CampaignInterrupted) as caught:
        RunCampaign(str(FAST_SCENARIO), [], 40, 1, executor, episode_log=log, run=SlowRow())
    thread.join()
    finished = caught.value.rows
    assert 3 <= len(finished) < 40
    logged = [json.loads(line) for line in log.read_text().splitlines()[1:]]
    assert sorted(r["seed"] for r in logged) == sorted(r["seed"] for r in finished)  # every finished one, on disk
    deadline = time.monotonic() + 10
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert multiprocessing.active_children() == []  # the workers ended, none left running
    # and the partial log resumes to the full campaign
    calls: list = []
    _, rows = RunCampaign(
        str(FAST_SCENARIO), [], 40, 1, SerialExecutor(), episode_log=log, resume=True, run=InterruptedAt(None, calls)
    )
    assert len(calls) == 40 - len(finished) and [r["seed"] for r in rows] == CampaignSeeds(1, 40)


def test_the_cli_interrupted_prints_one_line_exits_130_and_writes_the_partial_summary(tmp_path, monkeypatch, capsys):
    calls: list = []
    monkeypatch.setattr(campaign, "RunCase", lambda *a, **k: InterruptedAt(3, calls))
    out = tmp_path / "c.json"
    argv = ["campaign", "--scenario", str(FAST_SCENARIO), "--episodes", "5", "--seed", "2", "--executor", "serial"]
    assert main([*argv, "--json", str(out), "--figure", str(tmp_path / "c.png")]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"interrupted; 2 of 5 episodes finished, kept in {tmp_path / 'c.jsonl'} (--resume continues)" in err
    data = json.loads(out.read_text())
    assert data["summary"]["complete"] is False and data["summary"]["episodes"] == 2 and len(data["episodes"]) == 2
    assert (tmp_path / "c.png").stat().st_size > 10_000  # the figure of the finished episodes
    # Run again without --resume: the log is not replaced.
    assert main([*argv, "--json", str(out)]) == 2
    assert "--resume continues it, or remove it" in capsys.readouterr().err
    monkeypatch.setattr(campaign, "RunCase", lambda *a, **k: InterruptedAt(None, calls))
    assert main([*argv, "--json", str(out), "--resume"]) == 0
    data = json.loads(out.read_text())
    assert data["summary"]["complete"] is True and [r["seed"] for r in data["episodes"]] == CampaignSeeds(2, 5)
    assert calls == CampaignSeeds(2, 5)  # each episode ran once


def test_a_log_of_another_campaign_or_a_corrupted_one_is_refused_naming_file_and_line(tmp_path):
    log = tmp_path / "c.jsonl"
    RunCampaign(str(FAST_SCENARIO), [], 3, 1, SerialExecutor(), episode_log=log, run=InterruptedAt(None, []))
    seeds = CampaignSeeds(1, 3)
    with pytest.raises(ScenarioError, match=r"c.jsonl:1: seed is 1 in the log, 2 in this run"):
        EpisodeLog(log).Read(CampaignHeader(str(FAST_SCENARIO), [], 2), seeds)
    with pytest.raises(ScenarioError, match=r"c.jsonl:1: overrides is \[\] in the log"):
        EpisodeLog(log).Read(CampaignHeader(str(FAST_SCENARIO), ["sia.collision_threshold_N=1.5"], 1), seeds)
    lines = log.read_text().splitlines()
    log.write_text("\n".join([*lines[:2], lines[2][:40], lines[3]]) + "\n")  # a half-written line
    with pytest.raises(ScenarioError, match=r"c.jsonl:3: not a JSON line"):
        EpisodeLog(log).Read(CampaignHeader(str(FAST_SCENARIO), [], 1), seeds)
    log.write_bytes(b"\xff\xfe" + log.read_bytes())
    with pytest.raises(ScenarioError, match=r"c.jsonl: not UTF-8 text"):
        EpisodeLog(log).Read(CampaignHeader(str(FAST_SCENARIO), [], 1), seeds)
    log.write_text("\n".join([*lines, lines[2]]) + "\n")
    with pytest.raises(ScenarioError, match=r"c.jsonl:5: episode 1 is logged twice"):
        EpisodeLog(log).Read(CampaignHeader(str(FAST_SCENARIO), [], 1), seeds)


def test_a_last_line_cut_short_is_said_and_that_episode_runs_again(tmp_path, capsys):
    log = tmp_path / "c.jsonl"
    RunCampaign(str(FAST_SCENARIO), [], 3, 1, SerialExecutor(), episode_log=log, run=InterruptedAt(None, []))
    text = log.read_text()
    log.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 30])  # the last episode half-written
    calls: list = []
    _, rows = RunCampaign(
        str(FAST_SCENARIO), [], 3, 1, SerialExecutor(), episode_log=log, resume=True, run=InterruptedAt(None, calls)
    )
    assert "line 4 was cut short by a stopped run; that episode runs again" in capsys.readouterr().err
    assert calls == CampaignSeeds(1, 3)[2:] and len(rows) == 3
    assert [json.loads(line)["index"] for line in log.read_text().splitlines()[1:]] == [0, 1, 2]  # whole lines only


def test_the_cli_refuses_resume_without_a_log_before_any_work(tmp_path, capsys):
    argv = ["campaign", "--scenario", str(FAST_SCENARIO), "--episodes", "1", "--executor", "serial"]
    assert main([*argv, "--resume"]) == 2
    assert main([*argv, "--resume", "--episode-log", str(tmp_path / "none.jsonl")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and "needs the episode log" in err[0] and "does not exist" in err[1]
    assert list(tmp_path.iterdir()) == []


def test_the_summary_of_a_partial_run_counts_its_rows():
    rows = [Row(1), Row(2, success=False)]
    s = Summarize(rows)
    assert (s["episodes"], s["successes"], s["peak_contact_force_N"]) == (2, 1, 2.5)


@pytest.mark.slow
def test_ctrl_c_with_the_ray_executor_prints_one_line_exits_130_and_keeps_the_finished_episodes(tmp_path):
    """A terminal's Ctrl-C (SIGINT to the whole process group) during a Ray campaign."""
    import importlib.util
    import subprocess

    if importlib.util.find_spec("ray") is None:  # not importorskip: importing ray here would
        pytest.skip("ray is not installed")  # bind the later in-process local clusters off loopback
    import sys
    from pathlib import Path

    out = tmp_path / "c.json"
    log = out.with_suffix(".jsonl")
    command = [
        *(sys.executable, "-m", "drake_insert", "campaign", "--scenario", str(FAST_SCENARIO)),
        *("--set", "episode.max_sim_time_s=1", "--episodes", "30", "--seed", "3"),
        *("--executor", "ray", "--workers", "2", "--json", str(out)),
    ]
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        cwd=Path(__file__).resolve().parent.parent,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and process.poll() is None:
        if log.exists() and log.read_text().count("\n") >= 3:  # the header and two episodes
            break
        time.sleep(0.05)
    assert process.poll() is None, process.communicate()
    os.killpg(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    # Ray's own C++ logger may add a line while its workers are torn down ("[date time E pid
    # tid] task_manager.cc:...: Failed to push error to driver", seen once in 5 clean-clone
    # runs): not the campaign's output, so it is left out of the one-line count.
    ours = [line for line in stderr.splitlines() if not re.match(r"\[\d{4}-\d\d-\d\d [\d:,]+ [EWI] \d+ \d+\] \w+\.cc:", line)]
    assert len(ours) == 1 and "Traceback" not in stderr and "episodes finished, kept in" in ours[0], stderr
    kept = log.read_text().splitlines()[1:]
    assert len(kept) >= 2 and json.loads(out.read_text())["summary"]["episodes"] == len(kept)
    left = subprocess.run(["pgrep", "-g", str(process.pid)], capture_output=True, text=True).stdout.split()
    deadline = time.monotonic() + 10
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        left = subprocess.run(["pgrep", "-g", str(process.pid)], capture_output=True, text=True).stdout.split()
    assert left == []  # Ray's workers ended too
