"""Where a part's diagram build goes: cProfile of building the full insertion diagram
(after a warm-up build, which draws contact PIM's class prior) with the board as boxes or
as the mesh, and how SceneGraph's registration of anchored boxes grows with their count.

    python tools/profile_board_build.py [--part dip40_socket] [--builds 2] [--json OUT.json]
"""

import argparse
import cProfile
import json
import pstats
import time

from drake_insert.cell.parts import PartFootprint
from drake_insert.episode.run import BuildInsertionDiagram
from drake_insert.scenario import DEFAULT_SCENARIO, LoadScenario


def ProfileBuilds(part: str, geometry: str, builds: int) -> dict:
    """Total and top-5 (by own time) seconds over `builds` builds after one warm-up."""
    overrides = [f"component.footprint={PartFootprint(part)}", f"board.hydroelastic_geometry={geometry}"]
    BuildInsertionDiagram(LoadScenario(DEFAULT_SCENARIO, overrides), seed=0)
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    for _ in range(builds):
        BuildInsertionDiagram(LoadScenario(DEFAULT_SCENARIO, overrides), seed=0)
    profile.disable()
    total = time.perf_counter() - start
    stats = pstats.Stats(profile)
    rows = sorted(stats.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:5]  # type: ignore[attr-defined]
    top = [{"function": f"{name[0]}:{name[1]}({name[2]})", "calls": v[1], "own_s": v[2]} for name, v in rows]
    return {"part": part, "geometry": geometry, "builds": builds, "total_s": total, "top": top}


def RegistrationScaling(counts=(160, 320, 640)) -> list[dict]:
    """Seconds to register `count` anchored boxes straight into SceneGraph."""
    from pydrake.geometry import AddContactMaterial, Box, GeometryInstance, ProximityProperties
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    out = []
    for count in counts:
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.002), builder)
        properties = ProximityProperties()
        AddContactMaterial(dissipation=50.0, point_stiffness=2e6, properties=properties)
        start = time.perf_counter()
        for k in range(count):
            instance = GeometryInstance(RigidTransform([k * 1e-3, 0.0, 0.0]), Box(1e-3, 1e-3, 1e-3), f"b{k}")
            instance.set_proximity_properties(properties)
            scene_graph.RegisterAnchoredGeometry(plant.get_source_id(), instance)
        out.append({"boxes": count, "register_s": time.perf_counter() - start})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", default="dip40_socket")
    parser.add_argument("--builds", type=int, default=2)
    parser.add_argument("--json")
    args = parser.parse_args()
    result = {
        "profiles": [ProfileBuilds(args.part, g, args.builds) for g in ("boxes", "mesh")],
        "scenegraph_registration": RegistrationScaling(),
    }
    print(json.dumps(result, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
