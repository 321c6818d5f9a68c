"""Parametric description of the bundled `lad2d` phantom: a 2D left anterior descending artery.

Follows the paper's PCI trainer (Results 2D, Figure 2a): catheter entry at the ostium (top left,
near the image border), a main vessel with diagonal and septal side branches, a stenosis in the
branching area between prox-main and prox-side, a septal branch opposite prox-side that carries a
terminal signal, a narrowed ostium at med-side, a severe eccentric obstruction in the distal zone
(passable with the tip facing right of the travel direction), proximal targets ~25 mm from the
entry, medial ~3x farther (~75 mm), distal-main ~110 mm. Lumen diameters are those of adult
coronary arteries (main 3.5 -> 2.5 mm); 0.25 mm/px so the 0.89 mm wire is ~3.6 px wide.
"""

from __future__ import annotations

from dataclasses import dataclass

from gwtool.phantom.generate import Narrowing, VesselSpec


@dataclass
class Lad2dParams:
    """Knobs for lad2d variants (defaults: the bundled phantom)."""

    mm_per_px: float = 0.25
    size_px: tuple[int, int] = (480, 480)  # (height, width)
    depth_mm: float = 3.0  # channel depth of the 2D plate
    stenosis_diameter_mm: float = 1.6
    med_side_ostium_mm: float = 1.5
    distal_obstruction_mm: float = 1.3
    zones_mm: tuple[float, float] = (36.0, 86.0)  # proximal|medial and medial|distal boundaries along the main vessel


def lad2d_specs(p: Lad2dParams | None = None) -> list[VesselSpec]:
    """The vessel tree of lad2d in millimetres (x right, y down)."""
    p = p or Lad2dParams()
    main = VesselSpec(
        name="LAD",
        points_mm=[(4.0, 16.0), (20.0, 20.0), (36.0, 27.0), (51.0, 38.0), (63.0, 53.0),
                   (74.0, 70.0), (84.0, 90.0), (93.0, 110.0), (103.0, 130.0)],
        length_mm=120.0,
        diameter_mm=(3.5, 2.5),
        narrowings=[
            Narrowing(s_mm=15.0, diameter_mm=p.stenosis_diameter_mm, length_mm=6.0),
            Narrowing(s_mm=100.0, diameter_mm=p.distal_obstruction_mm, length_mm=5.0, offset_mm=0.35),
        ],
        targets={"prox-main": 27.0, "med-main": 75.0, "dist-main": 110.0},
    )
    return [
        main,
        # D1: the proximal diagonal (prox-side), leaving to the left of the travel direction.
        VesselSpec(name="D1", parent="LAD", origin_mm=19.0, angle_deg=-48.0, bend_deg=28.0,
                   wave_deg=6.0, length_mm=48.0, diameter_mm=(2.5, 1.9), targets={"prox-side": 7.0}),
        # S1: septal branch opposite D1 (terminal signal for the proximal targets).
        VesselSpec(name="S1", parent="LAD", origin_mm=22.0, angle_deg=55.0, bend_deg=-20.0,
                   length_mm=30.0, diameter_mm=(2.2, 1.7)),
        # S2: a septal branch between the proximal and medial targets.
        VesselSpec(name="S2", parent="LAD", origin_mm=46.0, angle_deg=50.0, bend_deg=-15.0,
                   wave_deg=5.0, length_mm=36.0, diameter_mm=(2.1, 1.6)),
        # D2: the second diagonal (med-side) with a narrowed ostium.
        VesselSpec(name="D2", parent="LAD", origin_mm=60.0, angle_deg=-42.0, bend_deg=30.0,
                   wave_deg=6.0, length_mm=56.0, diameter_mm=(2.3, 1.8),
                   narrowings=[Narrowing(s_mm=5.0, diameter_mm=p.med_side_ostium_mm, length_mm=4.0)],
                   targets={"med-side": 15.0}),
        # S3: the only, small branch of the distal zone.
        VesselSpec(name="S3", parent="LAD", origin_mm=91.0, angle_deg=45.0, bend_deg=-15.0,
                   length_mm=22.0, diameter_mm=(1.8, 1.4)),
    ]
