"""Dynamics randomization of the campaign (issue #20, item 6): drawn per episode from the
scenario's `randomization` ranges, reproducible from the seed, applied as validated overrides."""

import numpy as np
import pytest

from drake_insert.common.validation import ScenarioError
from drake_insert.experiments.campaign import DrawCase, DrawDynamics
from drake_insert.scenario import FAST_SCENARIO, LoadScenario


def test_dynamics_are_drawn_within_the_scenario_ranges_and_reproducible():
    base = LoadScenario(FAST_SCENARIO)
    r = base.randomization
    draws = [DrawDynamics(seed, base)[1] for seed in range(300)]
    assert DrawDynamics(7, base) == DrawDynamics(7, base) and DrawDynamics(7, base) != DrawDynamics(8, base)
    for name in (
        "friction_coefficient",
        "socket_mass_kg",
        "contact_stiffness_scale",
        "controller_gain_scale",
        "board_x_offset_m",
        "board_y_offset_m",
        "board_yaw_rad",
    ):
        low, high = getattr(r, name)
        values = np.array([d[name] for d in draws])
        assert np.all((low <= values) & (values <= high)), name
        assert values.min() < low + 0.1 * (high - low) and values.max() > high - 0.1 * (high - low), name  # spans it


def test_drawn_dynamics_reach_the_episode_scenario():
    base = LoadScenario(FAST_SCENARIO)
    overrides, values = DrawDynamics(3, base)
    s = LoadScenario(FAST_SCENARIO, overrides)
    assert s.contact.friction_coefficient == values["friction_coefficient"]
    assert s.component.body_mass_kg == values["socket_mass_kg"]
    assert s.contact.point_stiffness_N_m == pytest.approx(2.0e6 * values["contact_stiffness_scale"])
    assert s.driver.kp_per_s2 == pytest.approx(900.0 * values["controller_gain_scale"])
    assert s.driver.kd_per_s == pytest.approx(60.0 * np.sqrt(values["controller_gain_scale"]))  # same damping ratio
    assert s.board.position_m[:2] == pytest.approx([0.65 + values["board_x_offset_m"], 0.20 + values["board_y_offset_m"]])
    assert s.board.yaw_rad == values["board_yaw_rad"]


def test_the_fault_draws_do_not_depend_on_the_dynamics():
    # The dynamics use a stream of their own: a seed's faults and Table I values are those of issue #9's campaign.
    base = LoadScenario(FAST_SCENARIO)
    DrawDynamics(11, base)
    assert DrawCase(11) == DrawCase(11)
    assert (
        DrawDynamics(11, LoadScenario(FAST_SCENARIO, ["randomization.friction_coefficient=[]"]))[1].get("friction_coefficient")
        is None
    )


@pytest.mark.parametrize(
    "override",
    [
        "randomization.socket_mass_kg=[0.01, 0.001]",
        "randomization.friction_coefficient=[0.1, 5]",
        "randomization.board_yaw_rad=[-.inf, 0]",
        "randomization.controller_gain_scale=[1]",
    ],
)
def test_ranges_are_checked(override):
    with pytest.raises(ScenarioError, match=r"^randomization\."):
        LoadScenario(FAST_SCENARIO, [override])


@pytest.mark.slow
def test_the_dynamics_campaigns_missed_alarm_is_a_contact_the_sensor_cannot_resolve():
    """Seed 2594430149 (docs/SAFETY.md): pins sliding into the holes press 2.02 N on the board
    for one 4 ms step; the F/T sensor at the weld reads the same contact through the grasp and
    the socket's inertia as 1.98 N, so SIA does not alarm. Within DETECTION_TOLERANCE_N of the
    threshold it is listed, not counted as an undetected collision."""
    import dataclasses

    from drake_insert.episode.metrics import DETECTION_TOLERANCE_N, ForceMetricsFromSamples
    from drake_insert.episode.run import RunEpisode
    from drake_insert.experiments.campaign import RunCase

    seed = 2594430149
    row = RunCase(str(FAST_SCENARIO))(seed)  # the campaign's episode, F/T fault included
    assert row["faults"] == ["ft_sensor"] and row["success"] and row["attempts"] == 1 and row["collisions_detected"] == 0
    assert (row["collisions_occurred"], row["collisions_undetected"], row["collisions_unalarmed_within_tolerance"]) == (1, 0, 1)
    (stretch,) = row["unalarmed_stretches"]
    assert 2.0 < stretch["peak_N"] < 2.0 + DETECTION_TOLERANCE_N and stretch["end_s"] - stretch["start_s"] <= 0.004
    # The same episode without the F/T fault: an ideal sensor at the weld reads the contact below 2 N.
    case = DrawCase(seed)
    dynamics, _ = DrawDynamics(seed, LoadScenario(FAST_SCENARIO))
    scenario = LoadScenario(FAST_SCENARIO, dynamics)
    scenario = dataclasses.replace(
        scenario, instance=dataclasses.replace(scenario.instance, perception_error_m=case.perception_error_m)
    )
    result = RunEpisode(scenario, params=case.params, seed=seed)
    truth = np.linalg.norm(result.contact_force_W, axis=1)
    sensor = np.linalg.norm(result.tared_wrench[:, :3], axis=1)
    peak = int(np.argmax(truth))
    assert 2.0 < truth[peak] < 2.05 and 1.9 < sensor[peak] < 2.0  # the weld reads 1.98 N
    assert result.report["collisions"] == 0 and result.report["collisions_undetected"] == 0
    # Counted with no tolerance (the metric before): one undetected collision.
    assert ForceMetricsFromSamples(result.times_s, truth, detection_tolerance_N=0.0).collisions_undetected == 1
