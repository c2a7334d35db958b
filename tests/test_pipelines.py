"""End-to-end runs of the pipelines at tiny sizes, checked by what they wrote: the PIM and
episode objectives through `learn`, the `report` and `fig4` figures and numbers, and the
campaign."""

import csv
import json

import pytest

from drake_insert.cli import main
from drake_insert.parameters import GroupNames, LoadParams
from drake_insert.scenario import FAST_SCENARIO

pytestmark = pytest.mark.slow


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_learn_pim_runs_pim_objective_and_writes_its_run(tmp_path):
    out = tmp_path / "pim"
    args = ["learn", "--group", "pim", "--generations", "1", "--popsize", "2", "--tasks", "3"]
    assert main([*args, "--executor", "serial", "--out", str(out), "--seed", "3"]) == 0
    rows = _rows(out / "evaluations.csv")
    assert len(rows) == 2 and all(r["error"] == "" for r in rows)
    for r in rows:
        # Eq. (6) over 3 tasks: -100 per failure, -2 per trial (at least one), -t_comp.
        trials, success = float(r["mean_trials"]), float(r["success_rate"])
        assert 1.0 <= trials <= 20.0 and 0.0 <= success <= 1.0
        assert float(r["reward"]) == pytest.approx(-100 * (1 - success) - 2 * trials - float(r["t_comp_s"]), abs=1e-9)
        assert 0.0 < float(r["t_comp_s"]) < 5.0
    best = LoadParams(out / "best_params.yaml")
    assert set(GroupNames("pim")) <= set(best)
    # The prior Σ is not learned here: it stays the camera's (scenarios/paper_cell.yaml).
    assert best["pim.sigma_x_m"] == best["pim.sigma_y_m"] == 0.0001
    assert len(_rows(out / "generations.csv")) == 1
    assert (out / "learning_curves.png").stat().st_size > 10_000


def test_learn_low_runs_episode_objective_and_writes_its_run(tmp_path):
    out = tmp_path / "low"
    args = ["learn", "--group", "low", "--generations", "1", "--popsize", "2", "--scenario", str(FAST_SCENARIO)]
    assert main([*args, "--executor", "serial", "--out", str(out), "--seed", "5"]) == 0
    rows = _rows(out / "evaluations.csv")
    assert len(rows) == 2 and all(r["error"] == "" for r in rows)
    for r in rows:
        # A perfect socket inserts on the first attempt, without collision; the reward is
        # eq. (5) with the sensor's force (the tool's inertia: > 0, < the 2 N alarm).
        assert float(r["failed"]) == 0.0 and float(r["collisions"]) == 0.0 and float(r["attempts"]) == 1.0
        t, f = float(r["t_insert_s"]), float(r["sensor_force_N"])
        assert 0.5 < t < 10.0 and 0.0 < f < 2.0 and float(r["peak_force_N"]) < 2.0
        assert float(r["reward"]) == pytest.approx(-(t**2) - 0.1 * f, abs=1e-9)
    run = (out / "run.yaml").read_text()
    assert "EpisodeObjective" in run
    best = LoadParams(out / "best_params.yaml")
    assert set(GroupNames("low")) <= set(best)


def test_report_writes_its_figures_and_numbers(tmp_path):
    out = tmp_path / "report"
    args = ["report", "--out", str(out), "--tasks", "2", "--greedy-tasks", "1", "--scenario", str(FAST_SCENARIO)]
    assert main(args) == 0
    for name in ("fig5_pim_insertion.png", "pim_benchmark.png"):
        assert (out / name).stat().st_size > 10_000
    numbers = json.loads((out / "report.json").read_text())
    assert set(numbers) == {"paper", "fig5", "pim_benchmark"}
    assert numbers["fig5"]["success"] and numbers["fig5"]["attempts"] >= 2
    assert numbers["pim_benchmark"]["pim"]["num_tasks"] == 2 and numbers["pim_benchmark"]["greedy"]["num_tasks"] == 1


def test_fig4_runs_a_learn_runs_epochs_with_noise_and_writes_its_numbers(tmp_path):
    generations = tmp_path / "generations.csv"
    generations.write_text(
        "generation,best_reward,mean_reward,num_errors,sigma,occt.v_Q,occt.v_S,occt.horizon_s,occt.rate_hz,sia.alignment_offset_m\n"
        "0,-4.9,-6.0,0,0.2,10.0,100.0,1.0,10.0,0.015\n"
        "1,-2.6,-3.0,0,0.1,7.8,100.0,0.758,11.63,0.0165\n"
    )
    figure, report = tmp_path / "fig4.png", tmp_path / "fig4.json"
    args = ["fig4", "--generations", str(generations), "--epochs", "1", "--repeats", "2", "--executor", "serial"]
    assert main([*args, "--scenario", str(FAST_SCENARIO), "--figure", str(figure), "--json", str(report)]) == 0
    assert figure.stat().st_size > 10_000
    runs = json.loads(report.read_text())["runs"]
    assert list(runs) == ["gen 1 (learn -2.60)", "PIM0", "PIM1"]
    learned = runs["gen 1 (learn -2.60)"]
    assert learned["params"]["occt.horizon_s"] == 0.758 and learned["attempts"] == [1, 1]
    # The F/T noise (0.1 N) and the seeds make the repeats differ, on the sensor at least.
    first, second = learned["repeats"]
    assert first["seed"] != second["seed"] and first["max_sensor_force_N"] != second["max_sensor_force_N"]
    # A clean socket: no pin touches the board, the vertical moves stay within 1e-4 m.
    assert learned["max_contact_force_N"] == 0.0 and learned["max_horizontal_tracking_error_m"] < 1e-4
    # The PIM runs start from a perception error that collides: PIM moves the pose, and inserts.
    for label in ("PIM0", "PIM1"):
        assert runs[label]["all_succeeded"] and min(runs[label]["attempts"]) >= 2
        assert runs[label]["max_contact_force_N"] < 20.0


def test_campaign_writes_its_summary_rows_and_figure(tmp_path):
    report, figure = tmp_path / "campaign.json", tmp_path / "campaign.png"
    # Seed 127: both episodes draw the planner fault on one of their first two goals, the
    # first also a policy timeout at its first proposal (two short episodes).
    args = ["campaign", "--episodes", "2", "--seed", "127", "--executor", "serial", "--scenario", str(FAST_SCENARIO)]
    assert main([*args, "--json", str(report), "--figure", str(figure)]) == 0
    data = json.loads(report.read_text())
    summary, rows = data["summary"], data["episodes"]
    assert summary["episodes"] == 2 and len(rows) == 2
    assert summary["uncaught_exceptions"] == 0 and summary["collisions_undetected"] == 0
    assert summary["peak_contact_force_N"] == max(r["max_contact_force_N"] for r in rows) < 20.0
    assert summary["successes"] == sum(r["success"] for r in rows)
    # The injected faults end each episode safely, named in its reason.
    assert rows[0]["reason"].startswith("fault: policy timed out") and "policy" in rows[0]["faults"]
    assert rows[1]["reason"].startswith("infeasible: injected fault") and rows[1]["faults"] == ["planner"]
    assert summary["ended_by_fault"] == 2 and summary["successes"] == 0
    assert figure.stat().st_size > 10_000
