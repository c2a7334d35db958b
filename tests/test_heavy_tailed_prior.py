"""PIM's optional Student t prior on the board error (pim.board_error_dof): heavy tails for
a camera worse than Σ. Distances in metres."""

import dataclasses
import math

import numpy as np
import pytest

from drake_insert.cell.components import DefectModel
from drake_insert.common.validation import ScenarioError
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.config import PimConfig
from drake_insert.systems.pim.factory import MakePolicy
from drake_insert.systems.pim.posterior import ToleranceModel

SIGMA_M = 1e-4


def _model(dof: float) -> ToleranceModel:
    return ToleranceModel(2e-4, np.array([SIGMA_M, SIGMA_M]), DefectModel(), 8, dof=dof)


def test_the_t_prior_puts_about_nine_times_the_gaussian_mass_beyond_three_sigma():
    """P(|e| > 3 Σ): exp(-9/2) = 1.1 % for the Gaussian, (1 + 9/4)^-2 = 9.5 % for the
    bivariate t with 4 degrees of freedom (its radial q/2 is F(2, 4))."""
    rng = np.random.default_rng(0)
    n = 40_000
    for dof, expected in ((0.0, math.exp(-4.5)), (4.0, (1.0 + 9.0 / 4.0) ** -2)):
        e = _model(dof).sample_board_error(n, rng)
        tail = float(np.mean(np.sum((e / SIGMA_M) ** 2, axis=1) > 9.0))
        assert tail == pytest.approx(expected, abs=4.0 * math.sqrt(expected / n))


def test_the_walk_on_the_board_error_keeps_the_t_prior():
    """Metropolis with the t's log-density from a Gaussian start ends at the t's tail mass."""
    model = _model(4.0)
    rng = np.random.default_rng(1)
    e = rng.standard_normal((20_000, 2)) * SIGMA_M
    for _ in range(300):
        proposal = e + rng.standard_normal(e.shape) * SIGMA_M
        accept = np.log(rng.random(len(e))) < model.board_error_log_density(proposal) - model.board_error_log_density(e)
        e = np.where(accept[:, None], proposal, e)
    tail = float(np.mean(np.sum((e / SIGMA_M) ** 2, axis=1) > 9.0))
    assert tail == pytest.approx((1.0 + 9.0 / 4.0) ** -2, abs=0.012)


def test_the_online_update_estimates_the_t_scale_from_the_variance():
    scenario = LoadScenario()
    config = dataclasses.replace(
        scenario.pim, sigma_x_m=SIGMA_M, sigma_y_m=SIGMA_M, board_error_dof=4.0, prior_update="online", feedback="binary"
    )
    pim = MakePolicy("pim", scenario, config)
    xy = np.array([3e-4, 0.0])
    pim.report_success(xy)
    # variance dof/(dof-2) Σ0² = 2 Σ0² with the weight of 10 tasks, plus one x², over 11, as a scale: / 2.
    expected = np.sqrt((10 * 2 * SIGMA_M**2 + xy**2) / 11 / 2)
    np.testing.assert_allclose(pim.sigma_xy_m, expected, rtol=1e-12)


@pytest.mark.parametrize("dof", [1.0, 2.0, -3.0, 5000.0])
def test_a_bad_dof_names_the_field(dof):
    with pytest.raises(ScenarioError, match=r"pim\.board_error_dof"):
        PimConfig(board_error_dof=dof)
