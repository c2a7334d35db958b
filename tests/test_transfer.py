"""The transfer experiment's pieces (docs/TRANSFER.md): the family objective of `learn
--part all`, the insertable episode seeds of `episodes`, the press offset of `bench --only
sim --part`, the merged board tiles, and their command-line checks."""

import numpy as np
import pytest

from drake_insert.cell.components import is_insertable, pin_tolerances_m
from drake_insert.cell.models import board_boxes
from drake_insert.cell.parts import PartFootprint
from drake_insert.cli import main
from drake_insert.experiments.bench_sim import PressOffset_m
from drake_insert.experiments.part_episodes import InsertableSeeds, SummarizeEpisodes
from drake_insert.learning.objectives import PimFamilyObjective, PimObjective
from drake_insert.scenario import DEFAULT_SCENARIO, LoadScenario, SampleComponentInstance

MM = 1e-3
CHEAP_PIM = {"pim.num_samples": 30, "pim.num_generations": 2, "pim.population_size": 4, "pim.num_elite": 3}


def _part(name):
    return [f"component.footprint={PartFootprint(name)}"]


def test_the_family_objective_spreads_the_tasks_and_averages_over_all_of_them():
    parts = (("radial_cap_5mm", tuple(_part("radial_cap_5mm"))), ("to220_3", tuple(_part("to220_3"))))
    family = PimFamilyObjective(parts, str(DEFAULT_SCENARIO), num_tasks=5)
    assert [o.num_tasks for o in family.objectives()] == [3, 2]
    got = family.evaluate(CHEAP_PIM, seed=7)
    single = [
        PimObjective(str(DEFAULT_SCENARIO), o, num_tasks=n).evaluate(CHEAP_PIM, 7 + 1000 * k)
        for k, ((_, o), n) in enumerate(zip(parts, [3, 2]))
    ]
    # The trials are deterministic; eq. (6)'s reward also holds the measured compute time.
    for key in ("mean_trials", "success_rate"):
        expected = (3 * single[0].metrics[key] + 2 * single[1].metrics[key]) / 5
        assert got.metrics[key] == pytest.approx(expected, rel=1e-12)
    assert got.reward == pytest.approx((3 * single[0].reward + 2 * single[1].reward) / 5, abs=0.05)
    assert set(family.Definition()["family"]) == {"radial_cap_5mm", "to220_3"}


def test_insertable_seeds_skip_exactly_the_instances_no_pose_inserts():
    scenario = LoadScenario(overrides=_part("header_2x05"))  # delta 0.047 mm: many are not insertable
    seeds, skipped = InsertableSeeds(scenario, seed=0, count=4)
    delta = pin_tolerances_m(scenario.component, scenario.board)
    tips = lambda s: SampleComponentInstance(scenario, s).pin_offsets_m + SampleComponentInstance(scenario, s).perception_error_m  # noqa: E731
    assert len(seeds) == 4 and all(is_insertable(tips(s), delta) for s in seeds)
    assert skipped > 0


def test_episode_summary_counts_successes_on_insertable_instances_and_the_worst_force():
    row = dict(
        uncaught_exception="",
        insertable=True,
        success=True,
        attempts=2,
        max_contact_force_N=3.0,
        time_above_5N_s=0.0,
        longest_above_5N_s=0.0,
        collisions_detected=1,
        collisions_occurred=1,
        collisions_undetected=0,
        sim_time_s=7.0,
        wall_time_s=2.0,
    )
    rows = [
        row,
        dict(row, success=False, attempts=20, max_contact_force_N=4.5, insertable=False),
        {"seed": 3, "uncaught_exception": "ValueError: x"},
    ]
    s = SummarizeEpisodes(rows)
    assert (s["episodes"], s["insertable"], s["successes_insertable"], s["uncaught_exceptions"]) == (3, 1, 1, 1)
    assert s["peak_contact_force_N"] == 4.5 and s["mean_attempts_success"] == 2.0


@pytest.mark.parametrize("part", ["dip20_socket", "usb_b", "header_2x05"])
def test_the_press_offset_puts_every_pin_at_least_0_2_mm_off_every_hole(part):
    scenario = LoadScenario(overrides=_part(part))
    c = scenario.component
    xy, radii, holes = c.nominal_pin_xy_m(), c.pin_radii_m(), scenario.board.hole_radii_m(c.num_pins)
    offset = PressOffset_m(xy, radii, holes, 0.003)
    gap = np.linalg.norm(xy[:, None, :] + offset - xy[None], axis=-1) - radii[:, None] - holes[None]
    assert gap.min() >= 0.2 * MM - 1e-12
    assert np.linalg.norm(offset) <= 3 * MM * np.sqrt(2)


def test_merged_tiles_cover_the_same_board_with_fewer_boxes():
    scenario = LoadScenario(overrides=_part("dip40_socket"))
    c, b = scenario.component, scenario.board
    tiles = board_boxes(c, b)[c.num_pins * b.hole_facets :]
    assert len(tiles) == 7  # 3 columns beside and between the rows, 2 ends of each row
    # The tiles are disjoint and fill the outline minus the square hole cells: equal areas,
    # and sampled points are in a tile iff they are in no cell.
    from drake_insert.cell.models import hole_cell_half_sizes_m

    halves, holes = hole_cell_half_sizes_m(c, b), c.nominal_pin_xy_m()
    cells = np.sum((2 * halves) ** 2)
    assert sum(size[0] * size[1] for _, size, _ in tiles) == pytest.approx(np.prod(b.size_m) - cells, rel=1e-9)
    rng = np.random.default_rng(0)
    sx, sy = 0.5 * np.asarray(b.size_m)
    for p in np.column_stack([rng.uniform(-sx, sx, 2000), rng.uniform(-sy, sy, 2000)]):
        in_cell = np.any(np.all(np.abs(holes - p) < halves[:, None], axis=1))
        in_tile = sum(bool(np.all(np.abs(p - centre[:2]) < 0.5 * size[:2])) for centre, size, _ in tiles)
        assert in_tile == (0 if in_cell else 1)


def _refused(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err


def test_part_all_and_bench_part_are_checked_before_work(capsys):
    _refused(capsys, ["learn", "--group", "low", "--part", "all"], "--part all: only with --group pim")
    _refused(capsys, ["bench", "--only", "occt", "--part", "dip8_socket"], "--part: only with --only sim")
    _refused(capsys, ["episodes", "--part", "nope"], "--part: 'nope'")
