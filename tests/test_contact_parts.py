"""Contact PIM on parts with per-pin tolerances and a locating peg: the insertability test
with delta_k, the peg (shorter than the pins) as a contact point of its own, and the
contact posterior on a constructed part. Distances in metres."""

import dataclasses

import numpy as np
import pytest

from drake_insert.cell.components import BoardSpec, ComponentSpec, DefectModel, PinSpec, discs_intersect, pin_tolerances_m
from drake_insert.cell.contact_observation import (
    AcceptObservation,
    ComponentLeverArm_m,
    ContactModelConfig,
    FirstContacts,
    SimulateWrench,
    TipHeights_m,
    TouchingPins,
)
from drake_insert.episode.tasks import RunTask, Task, TaskWrenchModel
from drake_insert.systems.pim.config import PimConfig
from drake_insert.systems.pim.contact import ContactPimPolicy, InsertableMask
from drake_insert.systems.pim.factory import MakePolicy
from drake_insert.systems.pim.search import PimPolicy

MM = 1e-3


@dataclasses.dataclass
class _Cell:
    component: ComponentSpec
    board: BoardSpec
    defects: DefectModel


def PeggedPart() -> tuple[ComponentSpec, BoardSpec]:
    """Four Ø0.6 mm pins (3 mm long) 2.54 mm apart in a row, two of them in Ø0.8 mm holes
    (delta 0.1 mm) and two in Ø1.0 mm (0.2 mm), and a Ø1.5 mm peg 2 mm long (1 mm shorter)
    4 mm off the row in a Ø1.7 mm hole (0.1 mm)."""
    pins = [PinSpec(x * 2.54 * MM, 0.0, 0.6 * MM, 3 * MM) for x in (-1.5, -0.5, 0.5, 1.5)]
    peg = PinSpec(0.0, 4 * MM, 1.5 * MM, 2 * MM)
    board = BoardSpec(hole_diameters_m=[0.8 * MM, 1.0 * MM, 1.0 * MM, 0.8 * MM, 1.7 * MM])
    return ComponentSpec(pins=pins, pegs=[peg], body_size_m=[0.012, 0.012, 0.004]), board


def test_the_per_pin_insertability_mask_is_discs_intersect():
    c, b = PeggedPart()
    delta = pin_tolerances_m(c, b)
    np.testing.assert_allclose(delta, [0.1 * MM, 0.2 * MM, 0.2 * MM, 0.1 * MM, 0.1 * MM])
    rng = np.random.default_rng(2)
    d = DefectModel(0.5, 0.4 * MM).sample_pin_offsets_m(5, rng, size=3000) * c.bendable()[:, None]
    got = InsertableMask(d, delta)
    assert got.tolist() == [discs_intersect(-x, delta) for x in d]
    assert 0.2 < got.mean() < 0.9  # both classes exercised


def test_the_shorter_peg_bears_the_load_only_when_every_pin_is_in_its_hole():
    c, b = PeggedPart()
    delta, P, L = pin_tolerances_m(c, b), c.nominal_pin_xy_m(), ComponentLeverArm_m(c)
    heights = TipHeights_m(c)
    np.testing.assert_allclose(heights, [0, 0, 0, 0, 1 * MM])
    assert pytest.approx(0.1 + 3 * MM + 4 * MM) == L
    config = ContactModelConfig()
    rng = np.random.default_rng(0)
    # 0.15 mm along +x: the wide holes take their pins, the narrow ones and the peg's do not.
    d, xy = np.zeros((5, 2)), np.array([0.15 * MM, 0.0])
    touching = TouchingPins(d, xy, delta)
    assert touching.tolist() == [True, False, False, True, True]
    assert FirstContacts(touching, heights).tolist() == [True, False, False, True, False]
    # The board 0.15 mm off along +x and the narrow holes' pins bent 0.15 mm to follow it:
    # at x = 0 every pin is in its hole and the peg alone misses, so the CoP is the peg's.
    d, e = np.zeros((5, 2)), np.array([0.15 * MM, 0.0])
    d[[0, 3]] = e
    assert TouchingPins(d - e, np.zeros(2), delta).tolist() == [False, False, False, False, True]
    cops = []
    for _ in range(20):
        w = SimulateWrench(config, P, d, e, np.zeros(2), delta, L, rng, heights)
        obs, why = AcceptObservation(config, w, 28, L, P, 0.3 * MM)
        assert obs is not None, why
        cops.append(obs.cop_xy_m)
    np.testing.assert_allclose(np.mean(cops, axis=0), P[4], atol=0.4 * MM)  # the peg's axis at (0, 4 mm)


def test_the_factory_gives_mixed_drill_and_pegged_parts_contact_pim():
    c, b = PeggedPart()
    cell = _Cell(c, b, DefectModel())
    assert isinstance(MakePolicy("pim", cell, PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4)), ContactPimPolicy)
    binary = PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4, feedback="binary")
    assert type(MakePolicy("pim", cell, binary)) is PimPolicy


def test_contact_pim_on_the_pegged_part_needs_fewer_attempts_than_pass_fail():
    """The same 40 tasks (camera 0.1 mm, p_bend 1/8, rho 0.3 mm) with every failure's
    simulated wrench: contact PIM inserts as many and needs fewer attempts, and the
    posterior never bends the peg."""
    c, b = PeggedPart()
    delta = pin_tolerances_m(c, b)
    defects = DefectModel()
    rng = np.random.default_rng(4)
    tasks = []
    while len(tasks) < 40:
        d = defects.sample_pin_offsets_m(5, rng) * c.bendable()[:, None]
        task = Task(d, rng.normal(0.0, 0.1 * MM, 2))
        if task.insertable(delta):
            tasks.append(task)
    config = PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4, num_samples=300)
    model = TaskWrenchModel.FromComponent(config.contact, c, delta)
    results = {}
    for feedback in ("binary", "contact"):
        pim = MakePolicy("pim", _Cell(c, b, defects), dataclasses.replace(config, feedback=feedback))
        runs = [RunTask(pim, t, delta, 20, seed=i, wrench_model=model) for i, t in enumerate(tasks)]
        capped = np.mean([r.attempts if r.success else 21 for r in runs])
        results[feedback] = (sum(r.success for r in runs), capped)
        if feedback == "contact":
            assert not np.any(pim.posterior.all_d[:, 4])  # the peg is never bent
    (ok_b, capped_b), (ok_c, capped_c) = results["binary"], results["contact"]
    assert ok_c >= ok_b - 1 and ok_c >= 36, results
    assert capped_c < capped_b, results
