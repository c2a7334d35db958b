"""tools/contact_lateral_forces.py: the lateral-force ratios and their correlation with the
tip offset, on constructed collisions."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("contact_lateral_forces", ROOT / "tools" / "contact_lateral_forces.py")
assert _spec is not None and _spec.loader is not None
contact_lateral_forces = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(contact_lateral_forces)


def _collision(touching: int, fx_N: float, fy_N: float, offset_x_m: float, offset_y_m: float) -> dict:
    return {
        "touching": touching,
        "wrench": [fx_N, fy_N, -2.0, 0.0, 0.0, 0.0],  # the force, then the moment
        "normal_force_N": 2.0,
        "xy_m": [offset_x_m, offset_y_m],
        "board_error_m": [0.0, 0.0],
        "rejected": "",
    }


def test_a_lateral_force_that_follows_the_offset_correlates_and_a_constant_one_does_not():
    offsets_m = [-3e-4, -1e-4, 1e-4, 2e-4, 4e-4]
    following = [_collision(1, -1000.0 * x, 0.1, x, 0.0) for x in offsets_m]  # F_x = -1000 N/m * x
    constant = [_collision(8, -0.6, 0.0, x, 2e-4 - x) for x in offsets_m]
    rows = contact_lateral_forces.LateralForceRows(following + constant)
    assert rows["all"]["collisions"] == 10
    assert rows["1"]["corr_fx_offset_x"] == pytest.approx(-1.0)
    assert rows["1"]["fy_over_fz_mean"] == pytest.approx(0.05)
    assert rows["8"]["fx_over_fz_mean"] == pytest.approx(-0.3)
    assert rows["8"]["fx_over_fz_std"] == pytest.approx(0.0, abs=1e-12)
    assert rows["8"]["corr_fx_offset_x"] != rows["8"]["corr_fx_offset_x"]  # nan: nothing varies


@pytest.mark.parametrize(
    "content, named",
    [
        ({"summary": {}}, "collisions"),
        ({"collisions": [_collision(1, float("nan"), 0.0, 0.0, 0.0)]}, "collision 0"),
        ({"collisions": [dict(_collision(1, 0.1, 0.0, 0.0, 0.0), normal_force_N=float("inf"))]}, "collision 0"),
    ],
)
def test_a_bad_file_is_one_line_and_exit_2(tmp_path, content, named):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(content))
    out = tmp_path / "out.json"
    run = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "contact_lateral_forces.py"), str(bad), "--json", str(out)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and named in run.stderr
    assert not out.exists()
