"""Where a hydroelastic press's time goes: the cost of SceneGraph's contact-surface query
alone for a part's pins all resting 1 um deep on a board, against a plain slab (no holes,
the floor), the board mesh and the board boxes, at the given pin resolution fractions.
Each pin's tip lies 0.6 mm off its hole in x and y (bench_sim.PressCase's offset for the
DIP sockets).

    python tools/bench_contact_query.py [--part dip20_socket] [--fractions 0.5,1.0] [--json OUT.json]

Prints, per board and fraction: contact surfaces, polygons (each a SAP contact constraint),
and the median over 5 batches of 40 queries (ms per query).
"""

import argparse
import json
import os
import statistics
import time

from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    Cylinder,
    HydroelasticContactRepresentation,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from drake_insert.cell.models import ContactProperties, _ObjText, board_boxes, board_surface_mesh
from drake_insert.cell.parts import PartFootprint
from drake_insert.scenario import DEFAULT_SCENARIO, LoadScenario


def QueryCost(part: str, board_kind: str, fraction: float, depth_m: float = 1e-6) -> dict:
    scenario = LoadScenario(DEFAULT_SCENARIO, [f"component.footprint={PartFootprint(part)}"])
    c, b, contact = scenario.component, scenario.board, ContactProperties()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.002), builder)
    friction = CoulombFriction(contact.friction_coefficient, contact.friction_coefficient)
    rigid = ProximityProperties()
    AddRigidHydroelasticProperties(rigid)
    AddContactMaterial(dissipation=contact.hunt_crossley_dissipation_s_m, friction=friction, properties=rigid)
    world = plant.world_body()
    if board_kind == "slab":
        plant.RegisterCollisionGeometry(
            world, RigidTransform([0, 0, -b.thickness_m / 2]), Box(*b.size_m, b.thickness_m), "board", rigid
        )
    elif board_kind == "mesh":
        mesh = board_surface_mesh(c, b)
        assert mesh is not None, "the part's holes fit their cells"
        obj = _ObjText(*mesh)
        plant.RegisterCollisionGeometry(
            world, RigidTransform(), Mesh(InMemoryMesh(mesh_file=MemoryFile(obj, ".obj", "b.obj"))), "board", rigid
        )
    else:
        for k, (centre, size, yaw) in enumerate(board_boxes(c, b)):
            plant.RegisterCollisionGeometry(
                world, RigidTransform(RollPitchYaw(0, 0, yaw), centre), Box(*size), f"board{k}", rigid
            )
    socket = plant.AddRigidBody("socket")
    xy = c.nominal_pin_xy_m() + [0.0006, 0.0006]
    for k, ((x, y), r, length) in enumerate(zip(xy, c.pin_radii_m(), c.pin_lengths_m())):
        pin = ProximityProperties()
        AddCompliantHydroelasticProperties(fraction * r, contact.pin_hydroelastic_modulus_Pa, pin)
        AddContactMaterial(dissipation=contact.hunt_crossley_dissipation_s_m, friction=friction, properties=pin)
        pin.AddProperty("hydroelastic", "margin", contact.margin_m)
        plant.RegisterCollisionGeometry(socket, RigidTransform([x, y, length / 2 - depth_m]), Cylinder(r, length), f"pin{k}", pin)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    polygon = HydroelasticContactRepresentation.kPolygon
    surfaces = query.ComputeContactSurfaces(polygon)
    batches = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(40):
            query.ComputeContactSurfaces(polygon)
        batches.append((time.perf_counter() - start) / 40)
    return {
        "board": board_kind,
        "pin_resolution_fraction": fraction,
        "surfaces": len(surfaces),
        "polygons": int(sum(s.poly_mesh_W().num_faces() for s in surfaces)),
        "query_ms": 1e3 * statistics.median(batches),
        "load": os.getloadavg()[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", default="dip20_socket")
    parser.add_argument("--fractions", default="0.5,1.0")
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = []
    for fraction in (float(f) for f in args.fractions.split(",")):
        for board_kind in ("slab", "mesh", "boxes"):
            row = QueryCost(args.part, board_kind, fraction)
            rows.append(row)
            print(
                f"{args.part} fraction {fraction:<4} {board_kind:<5} surfaces {row['surfaces']:>3}  polygons {row['polygons']:>5}"
                f"  query {row['query_ms']:.3f} ms  load {row['load']:.2f}",
                flush=True,
            )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"part": args.part, "rows": rows}, f, indent=2)
            f.write("\n")


if __name__ == "__main__":
    main()
