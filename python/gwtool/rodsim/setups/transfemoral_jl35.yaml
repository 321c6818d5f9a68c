# A transfemoral approach to the left coronary ostium (clinical geometry, rounded): the same robot and
# valve as bench_jl35 at a femoral sheath, the 100 cm JL 3.5 guide walking from its tip: the primary
# curve (90 deg, R 15 mm, opened by the wire) out of the ostium, the 30 mm arm across the aortic root, the secondary curve
# as an S against the opposite wall (2 x 60 deg, R 20 mm), 40 mm up the ascending aorta, the aortic
# arch (180 deg, R 35 mm: adult arch radius of curvature about 30-40 mm), 300 mm down the descending
# aorta, an iliac bend (30 deg, R 80 mm) and the rest to the sheath. Total turning 420 deg (2 c Theta
# = 6.7 mm of clearance slack). For a 2D phantom the curve lies above the phantom's plane.
format: gwtool-setup
version: 1
name: transfemoral_jl35
description: Femoral access, aortic arch and a 6 Fr JL 3.5 guide engaged at the left coronary ostium
catheter:
  name: JL 3.5 6 Fr, transfemoral
  inner_diameter_mm: null
  mu_s: 0.10
  mu_k: 0.07
  segments:
    - straight_mm: 5.0
    - {radius_mm: 15.0, angle_deg: 90.0, toward: [0.0, 0.0, 1.0]}
    - straight_mm: 30.0
    - {radius_mm: 20.0, angle_deg: 60.0, toward: [-1.0, 0.0, 0.0]}
    - {radius_mm: 20.0, angle_deg: 60.0, toward: [1.0, 0.0, 0.0]}
    - straight_mm: 40.0
    - {radius_mm: 35.0, angle_deg: 180.0, toward: [-1.0, 0.0, 0.0]}
    - straight_mm: 300.0
    - {radius_mm: 80.0, angle_deg: 30.0, toward: [0.0, 1.0, 0.0]}
    - straight_mm: 407.6
drive:
  rollers:
    normal_force_n: 5.0
    mu_s: 0.25
    mu_k: 0.20
    axial_stiffness_n_per_m: 5000.0
    torsional_stiffness_nm_per_rad: 2.0e-4
  valve:
    normal_force_n: 0.5
    mu_s: 0.10
    mu_k: 0.08
    axial_stiffness_n_per_m: 1.0e5
    torsional_stiffness_nm_per_rad: 1.0e-2
  free_length_mm: 40.0
  support_diameter_mm: 2.5
wire:
  device: radifocus_035_angled
