"""Meshcat's drawing of the proposal: one disc per pin, of that pin's own tolerance, at its
hole moved by the proposed offset (no browser: the messages meshcat holds are read back)."""

import msgpack
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.trajectories import PiecewisePolynomial

from drake_insert.cell.components import pin_tolerances_m
from drake_insert.cell.parts import PartFootprint
from drake_insert.scenario import LoadScenario
from drake_insert.systems.policy import ProposalMessage
from drake_insert.systems.sia import Mode
from drake_insert.systems.viz import PROPOSAL, InsertionVisualizer, MakeMeshcat, ProposalDiscs

MM = 1e-3


@pytest.fixture(scope="module")
def meshcat():
    return MakeMeshcat()


def _Packed(meshcat, path: str, kind: str) -> dict:
    getter = {"object": meshcat._GetPackedObject, "transform": meshcat._GetPackedTransform}[kind]
    return msgpack.unpackb(getter(path))


def test_a_part_with_mixed_drills_gets_one_disc_per_pin_of_its_own_tolerance(meshcat):
    scenario = LoadScenario(overrides=[f"component.footprint={PartFootprint('usb_b')}"])
    c, b = scenario.component, scenario.board
    delta = pin_tolerances_m(c, b)
    assert len(set(np.round(delta, 9))) == 2  # contacts and shell legs: two tolerances
    X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, 0.3), [0.65, 0.2, 0.1])
    viz = InsertionVisualizer(meshcat, X_WB, c.nominal_pin_xy_m(), delta)
    context = viz.CreateDefaultContext()
    viz.GetInputPort("mode").FixValue(context, [float(Mode.ALIGN)])
    viz.GetInputPort("cartesian_trajectory").FixValue(context, PiecewisePolynomial(np.zeros((3, 1))))
    xy = np.array([0.12 * MM, -0.05 * MM])
    viz.GetInputPort("proposal").FixValue(context, ProposalMessage(proposal_id=0, xy_m=xy))
    viz.GetInputPort("belief").FixValue(context, np.zeros((3, 2)))
    simulator = Simulator(viz, context)
    simulator.AdvanceTo(0.1)

    # The proposal's frame is the perceived board frame moved by x̂* in the board plane.
    X_WP = np.array(_Packed(meshcat, PROPOSAL, "transform")["matrix"]).reshape(4, 4).T
    p_WP_expected = X_WB.multiply([xy[0], xy[1], 0.5e-4])
    assert X_WP[:3, 3] == pytest.approx(p_WP_expected, abs=1e-12)
    for k, (hole, d) in enumerate(zip(c.nominal_pin_xy_m(), delta)):
        path = f"{PROPOSAL}/pin{k}"
        geometry = _Packed(meshcat, path, "object")["object"]["geometries"][0]
        assert geometry["radiusTop"] == pytest.approx(d, abs=1e-12)
        X_PD = np.array(_Packed(meshcat, path, "transform")["matrix"]).reshape(4, 4).T
        assert X_PD[:2, 3] == pytest.approx(hole, abs=1e-12)
    assert not meshcat.HasPath(f"{PROPOSAL}/pin{c.num_pins}")


def test_proposal_discs_of_the_grid_share_one_radius():
    scenario = LoadScenario()
    c, b = scenario.component, scenario.board
    discs = ProposalDiscs(c.nominal_pin_xy_m(), pin_tolerances_m(c, b))
    assert len(discs) == c.num_pins == 8
    assert [d.radius_m for d in discs] == pytest.approx([0.2 * MM] * 8)
