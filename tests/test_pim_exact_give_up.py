"""tools/pim_exact_give_up.py: the bank's Bayes factor is the exact one. On a 2-pin socket
with the board exact it matches the closed form (quadrature over the bends) within its
binomial error, for pass/fail and for which pins touched; on the paper's 8-pin socket
counting each draw under every relabelling of its pins (the multiset rule) gives the same
Bayes factor as matching labelled pins on a larger bank."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate

from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.contact import InsertableMask
from drake_insert.systems.pim.posterior import TolerancePosterior

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("pim_exact_give_up", ROOT / "tools" / "pim_exact_give_up.py")
assert _spec is not None and _spec.loader is not None
tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tool)

MM = 1e-3
DELTA, RHO_MAX, P_BEND = 0.2 * MM, 0.5 * MM, 0.5


def _apart(r0: float, r1: float) -> float:
    """P(|d0 - d1| > 2 delta) for bends of lengths r0, r1 in independent uniform directions."""
    if r0 == 0.0 or r1 == 0.0:
        return float(max(r0, r1) > 2.0 * DELTA)
    c = (r0 * r0 + r1 * r1 - 4.0 * DELTA * DELTA) / (2.0 * r0 * r1)
    return 1.0 - math.acos(min(1.0, max(-1.0, c))) / math.pi  # cos(angle between) < c


def _closed_form() -> tuple[float, float]:
    """The exact Bayes factors after one failure at the nominal pose with the board exact,
    2 pins each bent with p by rho ~ U(0, rho_max): pass/fail (a non-insertable socket
    always fails) and pin 0 missing its hole while pin 1 enters (pin 0 bent by more than delta)."""
    p, q = P_BEND, 1.0 - P_BEND
    both_bent = scipy.integrate.dblquad(lambda r1, r0: _apart(r0, r1), 0, RHO_MAX, 0, RHO_MAX, epsabs=1e-14)[0]
    p_non = 2 * p * q * (RHO_MAX - 2 * DELTA) / RHO_MAX + p * p * both_bent / RHO_MAX**2
    hit = q + p * DELTA / RHO_MAX  # P(|d| <= delta) for one pin
    binary = (1.0 - p_non - hit * hit) / (1.0 - p_non)
    s_non_bent = scipy.integrate.dblquad(lambda r1, r0: _apart(r0, r1), DELTA, RHO_MAX, 0, DELTA, epsabs=1e-14)[0]
    s_non = p * q * (RHO_MAX - 2 * DELTA) / RHO_MAX + p * p * s_non_bent / RHO_MAX**2
    s_all = p * (RHO_MAX - DELTA) / RHO_MAX * hit
    which_pins = ((s_all - s_non) / (1.0 - p_non)) / (s_non / p_non)
    return binary, which_pins


def _relative_sd(n_ins: int, n_non: int, bank) -> float:
    """The binomial relative standard deviation of B = (n_ins / N_ins) / (n_non / N_non)."""
    return math.sqrt((1 - n_ins / bank.num_insertable) / n_ins + (1 - n_non / bank.num_non_insertable) / n_non)


def test_the_bank_matches_the_closed_form_on_two_pins():
    scenario = LoadScenario(
        None,
        [
            "component.columns=2",
            "component.rows=1",
            f"defects.p_bend={P_BEND}",
            f"defects.rho_max_m={RHO_MAX}",
            "pim.sigma_x_m=0",
            "pim.sigma_y_m=0",
        ],
    )
    model = TolerancePosterior.FromConfig(scenario.pim, scenario.component, scenario.board, scenario.defects).model
    bank = tool.Bank(model, 200_000, 100_000, seed=3)
    binary, which_pins = _closed_form()
    assert 0.3 < binary < 0.9 and 0.05 < which_pins < 0.8, (binary, which_pins)
    x = np.zeros(2)
    policy = tool.ExactGreedy(scenario, bank, "binary")
    node = policy.child(policy.root, x, np.zeros(2, np.int32), 1)
    assert node.num_non_insertable == bank.num_non_insertable  # a non-insertable socket fails everywhere
    assert node.bayes_factor == pytest.approx(binary, rel=4 * _relative_sd(node.num_insertable, node.num_non_insertable, bank))
    policy = tool.ExactGreedy(scenario, bank, "which_pins")
    node = policy.child(policy.root, x, np.array([1, 0], np.int32), 1)  # pin 0 missed, pin 1 entered
    sd = _relative_sd(node.num_insertable, node.num_non_insertable, bank)
    assert sd < 0.02 and node.bayes_factor == pytest.approx(which_pins, rel=4 * sd)


def test_counting_every_relabelling_is_the_labelled_posterior_on_eight_pins():
    scenario = LoadScenario(None, [])
    model = TolerancePosterior.FromConfig(scenario.pim, scenario.component, scenario.board, scenario.defects).model
    delta = float(model.delta_m)
    # A non-insertable task: pins 2 and 5 bent apart by 0.6 mm, the board 0.05 mm off.
    d_true = np.zeros((8, 2))
    d_true[2], d_true[5] = [0.28 * MM, 0.0], [-0.28 * MM, 0.05 * MM]
    e_true = np.array([0.05, -0.03]) * MM
    poses = np.array([[0.0, 0.0], [0.15, 0.0]]) * MM
    bank = tool.Bank(model, 300_000, 60_000, seed=5)
    policy = tool.ExactGreedy(scenario, bank, "which_pins")
    node, observed = policy.root, np.zeros(8, np.int32)
    for t, x in enumerate(poses):
        miss = np.sum((x + d_true - e_true) ** 2, axis=1) > delta * delta
        observed |= miss.astype(np.int32) << t
        node = policy.child(node, x, observed, t + 1)
    # The labelled rule on fresh prior draws: each pin's miss pattern equals its observed one.
    rng = np.random.default_rng(9)
    e, d = model.sample(1_500_000, rng)
    ins = InsertableMask(d, delta)
    patterns = np.zeros(d.shape[:2], np.int32)
    for t, x in enumerate(poses):
        patterns |= (np.sum((x + d - e[:, None, :]) ** 2, axis=-1) > delta * delta).astype(np.int32) << t
    match = np.all(patterns == observed, axis=1)
    n_ins, n_non = int(np.sum(match & ins)), int(np.sum(match & ~ins))
    labelled = (n_ins / ins.sum()) / (n_non / (~ins).sum())
    rel_sd = math.sqrt(1 / n_ins + 1 / n_non + _relative_sd(node.num_insertable, node.num_non_insertable, bank) ** 2)
    assert n_non >= 50 and 0.01 < labelled < 1.0, (n_ins, n_non, labelled)
    assert node.bayes_factor == pytest.approx(labelled, rel=4 * rel_sd), (node.bayes_factor, labelled, rel_sd)
    # The multiset rule keeps prod n_p! / K! more draws: here 2! 6! / 8! = 1/28 of a class matches labelled.
    assert node.num_non_insertable > 10 * n_non * bank.num_non_insertable / (~ins).sum()
