"""Force metrics from sampled histories."""

import numpy as np
import pytest

from drake_insert.metrics import ForceMetricsFromSamples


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
