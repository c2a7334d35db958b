"""Closed-loop insertion episodes: station + OCCT + SIA + policy (full physics)."""

import numpy as np
import pytest

from drake_insert.cell.components import ComponentInstance
from drake_insert.episode.rewards import InsertionReward
from drake_insert.episode.run import RunEpisode
from drake_insert.scenario import LoadScenario
from drake_insert.systems.policy import ScriptedPolicy
from drake_insert.systems.sia import Mode, TimelineViolations
from tests.conftest import CLEAN

# Full-physics episodes and simulations: `make test-fast` leaves them out.
pytestmark = pytest.mark.slow


def _assert_fig3(result):
    assert TimelineViolations(result.timeline) == []


def _reaction_times_s(result, threshold_N):
    """For each detected collision: ground-truth threshold crossing → SAFE entered."""
    force = np.linalg.norm(result.contact_force_W, axis=1)
    safe_entries = [t for t, m in result.timeline if Mode(m) == Mode.SAFE]
    reactions = []
    for t_safe in safe_entries:
        before = result.times_s[(result.times_s <= t_safe + 1e-9)]
        above = force[: len(before)] > threshold_N
        # the last rising edge before the lift was commanded
        rising = np.flatnonzero(np.diff(np.concatenate([[False], above])) == 1)
        reactions.append(t_safe - before[rising[-1]])
    return reactions


def test_true_pose_without_defects_inserts_on_the_first_attempt():
    scenario = LoadScenario(overrides=CLEAN)
    result = RunEpisode(scenario)
    r = result.report
    assert r["success"] and r["attempts"] == 1 and r["collisions"] == 0
    assert r["max_contact_force_N"] < scenario.sia.collision_threshold_N
    # Eq. (5)'s F is the wrist sensor's: the moving tool's inertia shows where the pins
    # touch nothing, and the reward is eq. (5) with it.
    assert 0.01 < r["max_sensor_force_N"] < scenario.sia.collision_threshold_N
    assert r["reward"] == InsertionReward(r["insertion_time_s"], 0, r["max_sensor_force_N"], False, False)
    assert r["final_xy_error_m"] <= 0.0002
    assert r["max_horizontal_tracking_error_m"] <= 1e-4
    _assert_fig3(result)


def test_perception_error_collides_lifts_and_succeeds_on_the_second_attempt():
    """Perceived pose 0.4 mm off in X; a policy that returns the true pose second."""
    scenario = LoadScenario(overrides=CLEAN)
    n = scenario.component.num_pins
    instance = ComponentInstance(pin_offsets_m=np.zeros((n, 2)), perception_error_m=np.array([0.0004, 0.0]))
    policy = ScriptedPolicy([[0.0, 0.0], [-0.0004, 0.0]])
    result = RunEpisode(scenario, policy=policy, instance=instance)
    r = result.report
    assert r["success"] and r["attempts"] == 2 and r["collisions"] == 1
    assert r["max_contact_force_N"] < 20.0
    # At the collision the sensor reads the pin force (plus the tool's deceleration).
    assert r["max_sensor_force_N"] > 0.8 * r["max_contact_force_N"]
    assert r["longest_above_5N_s"] < 0.05
    reactions = _reaction_times_s(result, scenario.sia.collision_threshold_N)
    assert len(reactions) == 1 and 0.0 <= reactions[0] <= 0.010
    _assert_fig3(result)


def test_uninsertable_component_fails_without_exceeding_the_force_limits():
    """Two pins bent apart by 0.5 mm (> 2 δ): no pose inserts both."""
    scenario = LoadScenario(overrides=CLEAN + ["sia.max_failures=3"])
    n = scenario.component.num_pins
    offsets = np.zeros((n, 2))
    offsets[0] = [-0.00025, 0.0]
    offsets[n - 1] = [0.00025, 0.0]
    instance = ComponentInstance(pin_offsets_m=offsets, perception_error_m=np.zeros(2))
    result = RunEpisode(scenario, policy=ScriptedPolicy([[0.0, 0.0], [0.0001, 0.0], [-0.0001, 0.0]]), instance=instance)
    r = result.report
    assert not r["success"] and r["reason"] == "max_failures" and r["collisions"] == 3
    assert r["max_contact_force_N"] < 20.0 and r["longest_above_5N_s"] < 0.05
    assert Mode[r["timeline"][-1][1]] == Mode.FAILED
    _assert_fig3(result)


def test_pim_inserts_a_bent_pin_under_a_large_perception_error():
    """Issue #5, full physics: pin 5 bent 0.25 mm (> δ) and the camera 0.3 mm off (3 σ of
    the camera model); PIM (the default policy, scenario defaults) finds a pose that fits
    every pin after colliding at the perceived pose, and every collision is safe."""
    scenario = LoadScenario()
    pins = np.zeros((scenario.component.num_pins, 2))
    pins[5] = [-0.00025, 0.0]
    instance = ComponentInstance(pin_offsets_m=pins, perception_error_m=np.array([0.0003, 0.0]))
    result = RunEpisode(scenario, instance=instance, seed=0)
    r = result.report
    assert r["policy"] == "pim"
    assert r["success"], r["reason"]
    assert 2 <= r["attempts"] <= 6 and r["collisions"] == r["attempts"] - 1
    assert r["collisions_undetected"] == 0
    assert r["max_contact_force_N"] < 20.0 and r["longest_above_5N_s"] < 0.05
    # Every pin tip within δ of its true hole, up to the hydroelastic contact's compliance: a
    # pin pressed against its hole's wall sinks a few µm into it (0.7 µm here with the
    # calibrated contact model's search, which inserts against the wall).
    assert r["final_xy_error_m"] <= 0.0002 + 5e-6
    _assert_fig3(result)


def test_the_fast_cell_detects_and_recovers_like_the_paper_cell():
    """paper_cell_point.yaml (point contact, 4 ms step, 250 Hz F/T): the same scripted
    recovery as above, with the alarm and the lift as safe as at 2 ms."""
    from drake_insert.scenario import FAST_SCENARIO

    scenario = LoadScenario(FAST_SCENARIO, CLEAN)
    assert scenario.plant.time_step == 0.004 and scenario.plant.contact_model == "point"
    n = scenario.component.num_pins
    instance = ComponentInstance(pin_offsets_m=np.zeros((n, 2)), perception_error_m=np.array([0.0004, 0.0]))
    result = RunEpisode(scenario, policy=ScriptedPolicy([[0.0, 0.0], [-0.0004, 0.0]]), instance=instance)
    r = result.report
    assert r["success"] and r["attempts"] == 2 and r["collisions"] == 1 and r["collisions_undetected"] == 0
    assert 2.0 < r["max_contact_force_N"] < 20.0 and r["longest_above_5N_s"] < 0.05
    reactions = _reaction_times_s(result, scenario.sia.collision_threshold_N)
    assert len(reactions) == 1 and 0.0 <= reactions[0] <= 0.012  # three 4 ms samples
    _assert_fig3(result)
