"""Writes the part library models/parts/NAME/{NAME.kicad_mod, NAME.yaml} from the tables
below: the footprints in KiCad's s-expression format (written with kiutils) and the part
YAMLs with the datasheet values they need.

The dimensions are the nominal values of the datasheets named in each entry (KiCad
coordinates: mm, y down, pin 1 at the origin). A flat or square lead is given by its
circumscribed diameter (it passes a round hole iff its corners do). Lead lengths are the
length below the body after lead cutting where the datasheet lead is longer.

    python tools/write_parts.py
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

from kiutils.footprint import DrillDefinition, Footprint, Pad
from kiutils.items.common import Position
from kiutils.items.fpitems import FpCircle, FpRect

PARTS_DIR = Path(__file__).resolve().parents[1] / "models" / "parts"


@dataclass
class Part:
    name: str
    datasheet: str
    description: str
    # (number, x_mm, y_mm, drill_mm, plated)
    pads: list[tuple[str, float, float, float, bool]]
    body_rect_mm: tuple[float, float, float, float] | None  # F.Fab rectangle x0, y0, x1, y1
    pin_diameter_mm: float
    pin_length_mm: float
    body_height_mm: float
    body_mass_g: float
    body_circle_mm: tuple[float, float, float] | None = None  # F.Fab circle cx, cy, r
    tip_chamfer_mm: float = 0.0
    overrides: list[tuple[str, float, float]] = field(default_factory=list)  # pad, diameter, length (mm)
    peg_diameter_mm: float = 0.0
    peg_length_mm: float = 0.0
    notes: list[str] = field(default_factory=list)


def Dip(n: int, row_mm: float, drill_mm: float = 0.8) -> list[tuple[str, float, float, float, bool]]:
    """DIP pads as KiCad numbers them: 1..n/2 down the left row, then up the right one."""
    half = n // 2
    left = [(str(i + 1), 0.0, 2.54 * i, drill_mm, True) for i in range(half)]
    right = [(str(half + i + 1), row_mm, 2.54 * (half - 1 - i), drill_mm, True) for i in range(half)]
    return left + right


def Header(rows: int, columns: int, drill_mm: float = 1.0) -> list[tuple[str, float, float, float, bool]]:
    """Pin header pads numbered like KiCad's (odd in the first row for two rows)."""
    return [(str(rows * j + i + 1), 2.54 * i, 2.54 * j, drill_mm, True) for j in range(columns) for i in range(rows)]


def DipSocket(n: int, row_mm: float, width_mm: float, part_number: str, mass_g: float) -> Part:
    length = 2.54 * n / 2
    return Part(
        name=f"dip{n}_socket",
        datasheet=f"Mill-Max {part_number} (DIP socket, machined contacts, {row_mm / 2.54 * 100:.0f} mil rows)",
        description=f"DIP-{n} socket, {row_mm:g} mm row spacing, turned tails",
        pads=Dip(n, row_mm),
        body_rect_mm=(0.5 * (row_mm - width_mm), -1.27, 0.5 * (row_mm + width_mm), length - 1.27),
        pin_diameter_mm=0.46,  # tail Ø 0.018"
        pin_length_mm=3.18,  # tail length 0.125"
        body_height_mm=3.3,
        body_mass_g=mass_g,
        tip_chamfer_mm=0.05,
    )


PARTS = [
    DipSocket(8, 7.62, 10.1, "110-43-308-41-001000", 0.6),
    DipSocket(14, 7.62, 10.1, "110-43-314-41-001000", 1.0),
    DipSocket(20, 7.62, 10.1, "110-43-320-41-001000", 1.4),  # mass between the DIP-14 and DIP-40 entries
    DipSocket(40, 15.24, 17.7, "110-43-640-41-001000", 2.9),
    Part(
        name="header_1x06",
        datasheet='Samtec TSW-106-07-G-S (0.025" square posts, 2.54 mm pitch, single row)',
        description="1×6 pin header, 0.64 mm square posts",
        pads=Header(1, 6),
        body_rect_mm=(-1.27, -1.27, 1.27, 2.54 * 6 - 1.27),
        pin_diameter_mm=round(0.64 * math.sqrt(2), 4),  # circumscribed diameter of the 0.64 mm square
        pin_length_mm=3.05,  # tail length 0.120" (lead style -07)
        body_height_mm=2.54,
        body_mass_g=0.3,
        notes=["the square post's circumscribed Ø0.905 mm in KiCad's Ø1.0 mm drill: delta = 0.047 mm"],
    ),
    Part(
        name="header_2x05",
        datasheet='Samtec TSW-105-07-G-D (0.025" square posts, 2.54 mm pitch, double row)',
        description="2×5 pin header, 0.64 mm square posts",
        pads=Header(2, 5),
        body_rect_mm=(-1.27, -1.27, 2.54 + 1.27, 2.54 * 5 - 1.27),
        pin_diameter_mm=round(0.64 * math.sqrt(2), 4),
        pin_length_mm=3.05,
        body_height_mm=2.54,
        body_mass_g=0.5,
    ),
    Part(
        name="radial_cap_5mm",
        datasheet="Panasonic EEU-FR1C101 (aluminium electrolytic, Ø5 × 11 mm, F = 2.0 mm, lead Ø0.5 mm)",
        description="radial electrolytic capacitor Ø5 mm, 2 leads 2.0 mm apart",
        pads=[("1", 0.0, 0.0, 0.8, True), ("2", 2.0, 0.0, 0.8, True)],
        body_rect_mm=None,
        body_circle_mm=(1.0, 0.0, 2.5),
        pin_diameter_mm=0.5,
        pin_length_mm=4.0,  # leads cut to 4 mm below the body (datasheet: 15 mm min)
        body_height_mm=11.0,
        body_mass_g=0.4,
    ),
    Part(
        name="to220_3",
        datasheet="Texas Instruments LM317 / TO-220 KCS package (JEDEC TO-220AB, 3 leads 2.54 mm pitch)",
        description="TO-220-3 vertical, leads 0.81 × 0.5 mm",
        pads=[("1", 0.0, 0.0, 1.1, True), ("2", 2.54, 0.0, 1.1, True), ("3", 5.08, 0.0, 1.1, True)],
        body_rect_mm=(2.54 - 5.08, -3.15, 2.54 + 5.08, 1.4),
        pin_diameter_mm=round(math.hypot(0.81, 0.5), 4),  # circumscribed diameter of the 0.81 × 0.5 mm lead
        pin_length_mm=3.5,  # leads cut to 3.5 mm below the body (datasheet: 12.7 mm min)
        body_height_mm=15.6,  # body and tab
        body_mass_g=2.0,
    ),
    Part(
        name="usb_b",
        datasheet="Würth Elektronik 61400416121 (WR-COM USB 2.0 type B, horizontal THT)",
        description="USB type B receptacle: 4 contacts on a staggered 2.0 × 2.5 mm grid, 2 shell legs",
        pads=[
            ("1", 0.0, 0.0, 0.92, True),
            ("2", 0.0, 2.5, 0.92, True),
            ("3", 2.0, 2.5, 0.92, True),
            ("4", 2.0, 0.0, 0.92, True),
            ("5", 4.71, -4.77, 2.3, True),
            ("5", 4.71, 7.27, 2.3, True),
        ],
        body_rect_mm=(-1.2, -4.77 - 1.27, 16.5 - 1.2, 7.27 + 1.27),
        pin_diameter_mm=round(math.hypot(0.61, 0.3), 4),  # 0.61 × 0.3 mm contact tails
        pin_length_mm=3.3,
        overrides=[("5", round(math.hypot(1.9, 0.3), 4), 3.3)],  # 1.9 × 0.3 mm shell legs
        body_height_mm=10.9,
        body_mass_g=2.3,
    ),
    Part(
        name="rj45",
        datasheet="Amphenol RJHSE-5380 (shielded RJ45 jack, THT, with locating pegs)",
        description="RJ45 jack: 8 contacts in two staggered rows (1.02 mm pitch), 2 shield legs, 2 locating pegs",
        pads=[(str(k + 1), 1.02 * k, 1.78 * (k % 2), 0.89, True) for k in range(8)]
        + [("9", -3.9, 3.05, 1.57, True), ("9", 1.02 * 7 + 3.9, 3.05, 1.57, True)]
        + [("", -1.27, 6.35, 3.25, False), ("", 1.02 * 7 + 1.27, 6.35, 3.25, False)],
        body_rect_mm=(3.57 - 7.95, -2.2, 3.57 + 7.95, -2.2 + 21.3),
        pin_diameter_mm=0.46,
        pin_length_mm=3.3,
        overrides=[("9", round(math.hypot(1.0, 0.3), 4), 3.3)],  # 1.0 × 0.3 mm shield legs
        peg_diameter_mm=3.05,
        peg_length_mm=2.5,
        body_height_mm=13.4,
        body_mass_g=5.0,
    ),
]


def WriteFootprint(part: Part, path: Path) -> None:
    fp = Footprint.create_new(library_id=part.name, value=part.name, type="through_hole")
    fp.description = f"{part.description}. {part.datasheet}"
    fp.tags = "THT drake_insert"
    for number, x, y, drill, plated in part.pads:
        size = 1.6 * drill if drill < 1.5 else drill + 0.5
        fp.pads.append(
            Pad(
                number=number,
                type="thru_hole" if plated else "np_thru_hole",
                shape="circle",
                position=Position(X=round(x, 4), Y=round(y, 4)),
                size=Position(X=round(size, 3), Y=round(size, 3)),
                drill=DrillDefinition(diameter=drill),
                layers=["*.Cu", "*.Mask"],
            )
        )
    if part.body_rect_mm is not None:
        x0, y0, x1, y1 = (round(v, 4) for v in part.body_rect_mm)
        fp.graphicItems.append(FpRect(start=Position(X=x0, Y=y0), end=Position(X=x1, Y=y1), layer="F.Fab", width=0.1))
        m = 0.25
        fp.graphicItems.append(
            FpRect(
                start=Position(X=round(x0 - m, 4), Y=round(y0 - m, 4)),
                end=Position(X=round(x1 + m, 4), Y=round(y1 + m, 4)),
                layer="F.CrtYd",
                width=0.05,
            )
        )
    if part.body_circle_mm is not None:
        cx, cy, r = part.body_circle_mm
        fp.graphicItems.append(FpCircle(center=Position(X=cx, Y=cy), end=Position(X=cx + r, Y=cy), layer="F.Fab", width=0.1))
        courtyard = FpCircle(center=Position(X=cx, Y=cy), end=Position(X=cx + r + 0.25, Y=cy), layer="F.CrtYd", width=0.05)
        fp.graphicItems.append(courtyard)
    fp.to_file(str(path))


def PartYaml(part: Part) -> str:
    mm = lambda v: f"{v * 1e-3:.6g}"  # noqa: E731
    plated = sum(1 for p in part.pads if p[4])
    lines = [
        f"# {part.name}: {part.description}.",
        f"# Datasheet: {part.datasheet}.",
        *(f"# Note: {n}." for n in part.notes),
        "# Written by tools/write_parts.py; the footprint beside it gives the pads and drills.",
        f'description: "{part.description}"',
        f"num_pins: {plated}",
        f"num_pegs: {len(part.pads) - plated}",
        f"pin_diameter_m: {mm(part.pin_diameter_mm)}",
        f"pin_length_m: {mm(part.pin_length_mm)}",
        f"tip_chamfer_m: {mm(part.tip_chamfer_mm)}",
    ]
    if part.overrides:
        lines.append("pads:")
        lines += [f'  - {{pad: "{pad}", diameter_m: {mm(d)}, length_m: {mm(length)}}}' for pad, d, length in part.overrides]
    if part.peg_diameter_mm:
        lines += [f"peg_diameter_m: {mm(part.peg_diameter_mm)}", f"peg_length_m: {mm(part.peg_length_mm)}"]
    lines += [f"body_height_m: {mm(part.body_height_mm)}", f"body_mass_kg: {part.body_mass_g * 1e-3:.6g}"]
    return "\n".join(lines) + "\n"


def main() -> None:
    for part in PARTS:
        folder = PARTS_DIR / part.name
        folder.mkdir(parents=True, exist_ok=True)
        WriteFootprint(part, folder / f"{part.name}.kicad_mod")
        (folder / f"{part.name}.yaml").write_text(PartYaml(part))
        print(f"wrote {folder}")


if __name__ == "__main__":
    main()
