"""PIM's online prior update in the Drake diagram: SIA reports the inserted pose on its
`inserted` output, the policy system hands it to the policy's report_success, and the
episode returns the updated policy for the next task. Σ in metres."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from drake_insert.scenario import FAST_SCENARIO, LoadScenario
from drake_insert.systems.pim.factory import MakePolicy
from drake_insert.systems.policy import AdaptationPolicySystem, FailedAttempt, InsertedAttempt
from drake_insert.systems.sia import EpisodeStats, Memory, Outcome, _Inserted
from tests.conftest import CLEAN

SIGMA0_M = 0.3e-3


def _online_pim(scenario, prior_update="online"):
    config = dataclasses.replace(
        scenario.pim, sigma_x_m=SIGMA0_M, sigma_y_m=SIGMA0_M, prior_update=prior_update, feedback="binary"
    )
    return MakePolicy("pim", scenario, config)


def _expected_sigma(inserted_xy_m, n0=10.0):
    """Σ per axis after the inserted poses: (n0 Σ0² + Σ x²) / (n0 + n), square-rooted."""
    xy = np.asarray(inserted_xy_m, float).reshape(-1, 2)
    return np.sqrt((n0 * SIGMA0_M**2 + np.sum(xy**2, axis=0)) / (n0 + len(xy)))


def _ticked_policy_system(policy, inserted: InsertedAttempt | None, ticks: int):
    """The policy system alone, its inputs fixed, simulated for `ticks` periods."""
    system = AdaptationPolicySystem(policy, seed=0, period_s=0.005)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.GetInputPort("failed_attempt").FixValue(context, AbstractValue.Make(FailedAttempt()))
    if inserted is not None:
        system.GetInputPort("inserted").FixValue(context, AbstractValue.Make(inserted))
    simulator.Initialize()
    simulator.AdvanceTo(0.005 * ticks + 0.001)
    return system, context


def test_sia_reports_the_inserted_offset_only_once_the_episode_succeeded():
    xy = np.array([1e-4, -2e-4])
    running = Memory(xy_m=xy)
    assert not _Inserted(running).inserted
    failed = Memory(xy_m=xy, stats=EpisodeStats(outcome=Outcome.FAILED))
    assert not _Inserted(failed).inserted
    done = _Inserted(Memory(xy_m=xy, stats=EpisodeStats(outcome=Outcome.SUCCESS)))
    assert done.inserted and np.array_equal(done.xy_m, xy)


def test_the_policy_system_reports_a_success_once_and_leaves_the_given_policy_alone():
    scenario = LoadScenario(overrides=CLEAN)
    policy = _online_pim(scenario)
    xy = np.array([1e-4, -2e-4])
    system, context = _ticked_policy_system(policy, InsertedAttempt(True, xy), ticks=3)
    updated = system.policy(context)
    np.testing.assert_allclose(updated.sigma_xy_m, _expected_sigma([xy]), rtol=1e-12)
    assert not system.success_pending(context)
    # Reported once over three ticks (twice would give the n = 2 estimate), on a copy.
    assert not np.allclose(updated.sigma_xy_m, _expected_sigma([xy, xy]))
    np.testing.assert_array_equal(policy.sigma_xy_m, [SIGMA0_M, SIGMA0_M])
    # No insertion reported, or the port unconnected: Σ stays.
    for inserted in (InsertedAttempt(), None):
        system, context = _ticked_policy_system(_online_pim(scenario), inserted, ticks=2)
        np.testing.assert_array_equal(system.policy(context).sigma_xy_m, [SIGMA0_M, SIGMA0_M])


@pytest.mark.slow
def test_the_closed_loop_updates_sigma_and_the_next_episode_starts_from_it():
    """Fast cell, perfect socket and perception: PIM inserts at x* = 0 both times, so Σ
    shrinks to Σ0 √(10/11), then Σ0 √(10/12); with prior_update none it stays."""
    from drake_insert.episode.run import RunEpisode

    scenario = LoadScenario(FAST_SCENARIO, CLEAN)
    first = RunEpisode(scenario, policy=_online_pim(scenario), seed=0)
    assert first.report["success"] and first.report["attempts"] == 1
    inserted = np.array(first.report["attempted_xy_m"])
    np.testing.assert_allclose(first.policy.sigma_xy_m, _expected_sigma(inserted), rtol=1e-12)
    assert first.policy.sigma_xy_m[0] == pytest.approx(SIGMA0_M * math.sqrt(10 / 11), abs=1e-9)
    second = RunEpisode(scenario, policy=first.policy, seed=1)
    assert second.report["success"]
    both = np.vstack([inserted, second.report["attempted_xy_m"]])
    np.testing.assert_allclose(second.policy.sigma_xy_m, _expected_sigma(both), rtol=1e-12)
    still = RunEpisode(scenario, policy=_online_pim(scenario, prior_update="none"), seed=0)
    assert still.report["success"]
    np.testing.assert_array_equal(still.policy.sigma_xy_m, [SIGMA0_M, SIGMA0_M])
