"""tools/transfer_table.py: the transfer table reads each part's saved runs, and a part's
fine-tune row holds its generations, the reward spread and the PIM search it found."""

import importlib.util
import json
from pathlib import Path

import pytest

from drake_insert.cell.parts import PartNames

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("transfer_table", ROOT / "tools" / "transfer_table.py")
assert _spec is not None and _spec.loader is not None
transfer_table = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(transfer_table)

SEARCH = "pim.num_samples,pim.num_generations,pim.population_size,pim.num_elite"
HEADER = f"generation,index,seed,{SEARCH},success_rate,mean_trials,t_comp_s,reward,wall_time_s,error\n"


def _write_finetune(figures: Path, name: str) -> None:
    rows = [  # 2 generations x 3 candidates; the best is generation 1, candidate 2
        "0,0,1,990,16,6,6,0.8,5.0,1.0,-30.0,4.0,",
        "0,1,2,980,15,7,6,0.7,6.0,1.0,-40.0,6.0,",
        "0,2,3,970,16,5,5,0.9,4.0,1.0,-20.0,5.0,",
        "1,0,4,960,17,6,6,0.8,5.0,1.0,-25.0,5.0,",
        "1,1,5,950,16,6,5,0.8,5.0,1.0,-35.0,7.0,",
        "1,2,6,940,14,8,7,0.9,4.0,1.0,-15.0,3.0,",
    ]
    (figures / f"transfer_finetuned_{name}_evaluations.csv").write_text(HEADER + "\n".join(rows) + "\n")
    (figures / f"transfer_finetuned_{name}_generations.csv").write_text(
        f"generation,best_reward,mean_reward,num_errors,sigma,{SEARCH}\n"
        "0,-20.0,-30.0,0,0.2,970,16,5,5\n1,-15.0,-25.0,0,0.2,940,14,8,7\n"
    )
    (figures / f"transfer_finetuned_{name}_run.yaml").write_text("objective: PimObjective\ntasks: 25\ntask_seed: 2024\n")


def test_a_fine_tune_row_holds_its_generations_spread_and_best_search(tmp_path):
    _write_finetune(tmp_path, "dip8_socket")
    row = transfer_table.FineTuneRow(tmp_path, "dip8_socket")
    assert (row["evaluations"], row["generations"], row["popsize"], row["tasks_per_evaluation"]) == (6, 2, 3, 25)
    assert 0 < row["insertable_tasks"] <= 25
    assert (row["best_reward_first"], row["best_reward_last"], row["best_generation"]) == (-20.0, -15.0, 1)
    assert row["reward_std_within_generation_median"] == pytest.approx(10.0)  # both generations: s.d. 10
    assert row["evaluation_wall_time_s_median"] == pytest.approx(5.0)
    assert row["evaluation_wall_time_s_total"] == pytest.approx(30.0)
    assert row["best_params"] == {"pim.num_samples": 940, "pim.num_generations": 14, "pim.population_size": 8, "pim.num_elite": 7}
    assert transfer_table.FineTuneRow(tmp_path, "usb_b") is None
    text, _ = transfer_table.FineTuneTable(tmp_path)
    cells = f"| 25 ({row['insertable_tasks']}) | -20.0 | -15.0 | -30.0 | -25.0 | 10.0 | 5.0 | 30 | 940, 14, 8, 7 (gen. 1) |"
    assert f"| dip8_socket | 6 (2 × 3) {cells}" in text


def test_fewer_fine_tune_tasks_are_insertable_on_the_tight_header_than_on_the_dip8():
    # The same defect model: a bend the DIP-8's tolerance absorbs blocks the 1x6 header's.
    header, dip8 = (transfer_table.InsertableTrainingTasks(name, 25) for name in ("header_1x06", "dip8_socket"))
    assert 0 <= header < dip8 <= 25


def test_every_part_has_its_four_rows_in_each_table_and_a_missing_run_is_a_dash(tmp_path):
    summary = {"episodes": 10, "insertable": 10, "successes_insertable": 9, "mean_attempts_success": 3.0}
    summary |= {"peak_contact_force_N": 3.1, "time_above_5N_s_max": 0.0, "collisions_undetected": 0}
    (tmp_path / "transfer_episodes_family12x8_rj45.json").write_text(json.dumps({"parts": {"rj45": {"summary": summary}}}))
    bench = {"insertable_tasks": 30, "success_rate": 0.9, "false_give_up_rate": 0.05, "mean_attempts_success": 4.0}
    bench["mean_reward_eq6"] = -12.5
    (tmp_path / "transfer_pim_bench_finetuned_rj45.json").write_text(json.dumps({"tasks": 40, "policies": {"pim": bench}}))
    bench_ev = dict(bench, false_give_up_rate=0.0)
    (tmp_path / "transfer_pim_bench_finetuned_evidence_rj45.json").write_text(
        json.dumps({"tasks": 40, "policies": {"pim": bench_ev}})
    )
    tables = {sets: transfer_table.Table(tmp_path, sets) for sets in (transfer_table.SETS_BEFORE, transfer_table.SETS_EVIDENCE)}
    for text, _ in tables.values():
        assert len(text.splitlines()[2:]) == 4 * len(PartNames())
    rows = {
        sets: {line.split(" | ")[1]: line for line in text.splitlines()[2:] if line.startswith("| rj45 |")}
        for sets, (text, _) in tables.items()
    }
    before, evidence = rows[transfer_table.SETS_BEFORE], rows[transfer_table.SETS_EVIDENCE]
    assert "| 9/10 | 3.00 | 3.10 | 0.000 | 0 |" in before["family-learned"]
    assert "| 30 / 40 | 90.0 | 5.0 | 4.00 | -12.50 | – |" in before["fine-tuned"]
    assert "| 30 / 40 | 90.0 | 0.0 | 4.00 | -12.50 | – |" in evidence["fine-tuned"]
    assert "| – / – | – |" in evidence["family-learned"]  # its episodes belong to the other give-up
    data = tables[transfer_table.SETS_BEFORE][1]
    assert data["rj45"]["default"] == {"pim_bench": None, "episodes": None}
    assert tables[transfer_table.SETS_EVIDENCE][1]["rj45"]["transferred_ev"] == {"pim_bench": None, "episodes": None}
