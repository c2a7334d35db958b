"""Force metrics from sampled histories."""

import numpy as np
import pytest

from drake_insert.episode.metrics import ForceMetricsFromSamples


def test_collisions_are_counted_once_per_stretch_and_bounces_are_merged():
    t = np.arange(0.0, 2.0, 0.002)
    f = np.zeros_like(t)
    f[(t >= 0.2) & (t < 0.23)] = 6.0  # a collision, 30 ms above 5 N
    f[(t >= 0.232) & (t < 0.24)] = 3.0  # the socket bouncing: same collision
    f[(t >= 1.0) & (t < 1.01)] = 2.5  # a second, light collision
    m = ForceMetricsFromSamples(t, f, collision_threshold_N=2.0)
    assert m.collisions_occurred == 2
    assert m.max_contact_force_N == 6.0
    assert m.longest_above_5N_s == pytest.approx(0.030, abs=0.0021)
    assert m.time_above_5N_s == pytest.approx(0.030, abs=0.0021)


def test_no_contact_gives_zeros():
    m = ForceMetricsFromSamples(np.arange(0, 1, 0.01), np.zeros((100, 3)))
    assert (m.max_contact_force_N, m.collisions_occurred, m.longest_above_5N_s) == (0.0, 0, 0.0)


def test_a_collision_is_detected_only_by_an_alarm_inside_it_or_just_before_it():
    t = np.arange(0.0, 3.0, 0.002)
    f = np.zeros_like(t)
    f[(t >= 0.5) & (t < 0.52)] = 3.0  # collision 1: alarmed 4 ms in
    f[(t >= 1.5) & (t < 1.52)] = 3.0  # collision 2: a biased sensor alarmed 30 ms early
    f[(t >= 2.5) & (t < 2.52)] = 3.0  # collision 3: the only alarm near it is 0.4 s early
    m = ForceMetricsFromSamples(t, f, collision_threshold_N=2.0, detected_times_s=[0.504, 1.47, 2.1])
    assert (m.collisions_occurred, m.collisions_undetected) == (3, 1)
    # Three alarms, three collisions, yet one collision went unnoticed: counts alone hide it.
    assert ForceMetricsFromSamples(t, f, detected_times_s=[]).collisions_undetected == 3


def test_a_missed_alarm_is_an_undetected_collision_only_beyond_what_the_sensor_can_resolve():
    t = np.arange(0.0, 3.0, 0.002)
    f = np.zeros_like(t)
    f[(t >= 0.5) & (t < 0.504)] = 2.02  # one 4 ms step 0.02 N above the threshold, no alarm
    f[(t >= 1.5) & (t < 1.504)] = 2.15  # one step 0.15 N above it, no alarm: missed
    f[(t >= 2.5) & (t < 2.504)] = 10.0  # a one-step spike, no alarm: missed
    m = ForceMetricsFromSamples(t, f, collision_threshold_N=2.0)
    assert m.collisions_occurred == 3
    assert (m.collisions_undetected, m.collisions_unalarmed_within_tolerance) == (2, 1)
    assert [s["peak_N"] for s in m.unalarmed_stretches] == [2.02, 2.15, 10.0]  # every one listed
    assert m.unalarmed_stretches[0]["start_s"] == pytest.approx(0.5)
    # The tolerance is the metric's only allowance: without it all three count.
    assert ForceMetricsFromSamples(t, f, detection_tolerance_N=0.0).collisions_undetected == 3
    alarmed = ForceMetricsFromSamples(t, f, detected_times_s=[0.5, 1.5, 2.5])
    assert (alarmed.collisions_undetected, alarmed.collisions_unalarmed_within_tolerance) == (0, 0)
