"""The board as one rigid hydroelastic surface mesh (cell/models.board_surface_mesh): the
same solid as the tangent boxes, its holes where the footprint's pads are, with the
footprint's drills, and one proximity geometry in the station."""

import numpy as np
import pytest

from drake_insert.cell.components import BoardSpec, ComponentSpec
from drake_insert.cell.footprints import ReadFootprint
from drake_insert.cell.models import board_boxes, board_surface_mesh
from drake_insert.cell.parts import PartFootprint
from drake_insert.scenario import DEFAULT_SCENARIO, FAST_SCENARIO, LoadScenario


def _Part(name: str, scenario=DEFAULT_SCENARIO, overrides=()):
    return LoadScenario(scenario, [f"component.footprint={PartFootprint(name)}", *overrides])


def _PolygonArea(c: ComponentSpec, b: BoardSpec) -> float:
    n = b.hole_facets
    return float(np.sum(n * b.hole_radii_m(c.num_pins) ** 2 * np.tan(np.pi / n)))


@pytest.mark.parametrize("part", ["dip40_socket", "rj45", "usb_b"])
def test_the_mesh_is_the_closed_board_minus_its_polygonal_holes(part):
    """Top faces up and tiling the outline minus the holes' polygons exactly; the enclosed
    volume (divergence theorem, which needs every face turned outward) is that area times
    the thickness."""
    s = _Part(part)
    c, b = s.component, s.board
    vertices, triangles = board_surface_mesh(c, b)
    P = vertices[triangles]
    normals = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    top = np.all(P[:, :, 2] == 0.0, axis=1)
    expected_area = b.size_m[0] * b.size_m[1] - _PolygonArea(c, b)
    assert np.all(normals[top, 2] > 0.0)
    assert abs(0.5 * normals[top, 2].sum() - expected_area) < 1e-12
    volume = np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum() / 6.0
    assert abs(volume - expected_area * b.thickness_m) < 1e-15


def test_the_dip40_holes_are_at_the_footprint_pads_with_their_drills():
    """Each hole's wall: its polygon's vertices at r/cos(pi/n) from the pad and its edges'
    midpoints (the inscribed circle) at the drill radius, within 1e-9 m of the footprint."""
    s = _Part("dip40_socket")
    c, b = s.component, s.board
    pads = ReadFootprint(PartFootprint("dip40_socket")).pads
    vertices, triangles = board_surface_mesh(c, b)
    P = vertices[triangles]
    walls = ~np.all(P[:, :, 2] == P[:, :1, 2], axis=1)
    n = b.hole_facets
    for pad in pads:
        r = 0.5 * pad.drill_m
        centre = np.array([pad.x_m, pad.y_m])
        near = np.linalg.norm(P[:, :, :2].mean(axis=1) - centre, axis=1) < 2 * r
        wall = P[walls & near]
        assert len(wall) == 2 * n
        distances = np.linalg.norm(wall[:, :, :2] - centre, axis=2)
        assert np.max(np.abs(distances - r / np.cos(np.pi / n))) < 1e-9
        top_edges = [t[t[:, 2] == 0.0][:, :2] for t in wall]
        midpoints = np.array([e.mean(axis=0) for e in top_edges if len(e) == 2])
        assert len(midpoints) == n
        assert np.max(np.abs(np.linalg.norm(midpoints - centre, axis=1) - r)) < 1e-9


def _BoardGeometryCount(scenario) -> int:
    from pydrake.geometry import Role

    from drake_insert.stations.sim import MakeStation

    station, _ = MakeStation(scenario)
    inspector = station.GetSubsystemByName("scene_graph").model_inspector()
    ids = inspector.GetAllGeometryIds(Role.kProximity)
    return sum(1 for i in ids if inspector.GetName(i).split("::")[-1].startswith("board"))


def test_the_dip40_board_is_one_geometry_in_hydroelastic_contact_and_its_boxes_in_point_contact():
    hydroelastic = _Part("dip40_socket")
    assert _BoardGeometryCount(hydroelastic) == 1
    point = _Part("dip40_socket", FAST_SCENARIO)
    assert _BoardGeometryCount(point) == len(board_boxes(point.component, point.board)) == 647
    boxes = _Part("dip40_socket", overrides=["board.hydroelastic_geometry=boxes"])
    assert _BoardGeometryCount(boxes) == 647


def test_holes_too_wide_to_fan_from_their_cells_fall_back_to_the_boxes():
    """A 2.6 mm drill on the 2.54 mm grid reaches out of its cell: no mesh (AddBoard registers
    the boxes). A 2.5 mm drill still fits: every polygon vertex sees its cell's corner."""
    assert board_surface_mesh(ComponentSpec(), BoardSpec(hole_diameter_m=0.0026)) is None
    assert board_surface_mesh(ComponentSpec(), BoardSpec(hole_diameter_m=0.0025)) is not None


def test_a_bad_hydroelastic_geometry_is_a_one_line_error():
    from drake_insert.common.validation import ScenarioError

    with pytest.raises(ScenarioError, match=r"board.hydroelastic_geometry: 'tets': 'mesh' or 'boxes'"):
        LoadScenario(DEFAULT_SCENARIO, ["board.hydroelastic_geometry=tets"])


@pytest.mark.slow
def test_the_paper_socket_presses_the_mesh_board_as_hard_as_the_boxes():
    """Full physics, hydroelastic: all 8 pins pressed 1 mm below the surface by the position
    controller (bench_sim.PressCase) rest on the compliant grasp's ~4.4 N on either board,
    within 0.5 % of each other."""
    from pydrake.systems.analysis import Simulator

    from drake_insert.experiments.bench_sim import PressCase, _nominal_scenario
    from drake_insert.stations.sim import MakeStation

    forces = []
    for geometry in ("boxes", "mesh"):
        base = LoadScenario(DEFAULT_SCENARIO, [f"board.hydroelastic_geometry={geometry}"])
        scenario = _nominal_scenario(base, "hydroelastic_with_fallback")
        station, _ = MakeStation(scenario)
        trajectory, end_s, _ = PressCase(scenario, duration_s=0.5)
        simulator = Simulator(station)
        context = simulator.get_mutable_context()
        station.GetInputPort("joint_trajectory").FixValue(context, trajectory)
        station.GetInputPort("tare_request").FixValue(context, [0.0])
        simulator.AdvanceTo(end_s)
        forces.append(np.asarray(station.GetOutputPort("contact_force_W").Eval(context)))
    boxes, mesh = forces
    assert 4.0 < boxes[2] < 5.0
    assert abs(mesh[2] - boxes[2]) <= 0.005 * boxes[2]
    assert np.linalg.norm(mesh[:2] - boxes[:2]) <= 0.005 * boxes[2]
