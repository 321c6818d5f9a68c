# The paper's bench (Kweon et al., robot section): a roller robot pushes a Terumo Radifocus 0.035 in
# wire through a hemostasis valve into a Heartrail II JL 3.5 guiding catheter engaged at the ostium of
# the PCI trainer. gwtool's default set-up (gwtool.rodsim.setup).
#
# Catheter: Terumo Heartrail II, 6 Fr, JL 3.5, 100 cm; 6 Fr guides have a lumen of 0.070-0.071 in
# (1.78-1.80 mm; inner_diameter_mm null takes the phantom's 1.8 mm). Judkins left shape (Judkins 1967,
# Radiology 89:815): a primary curve of about 90 deg at the tip and a secondary curve 3.5 cm back
# (the "3.5"). On the bench the tip curve brings the catheter down into the phantom's channel: from the
# tip, a 5 mm stub in the channel, the primary curve rising out of the plane (R 15 mm: a bare JL
# primary curve is about 8-10 mm, but a 0.035 in wire inside opens it, which is why clinicians pull
# the wire back to let the shape re-form; the catheter is rigid in gwtool), the 35 mm arm,
# the secondary curve (R 20 mm) turning back over the phantom, 300 mm across the bench, a U-turn (R 75
# mm) from the robot standing beside the phantom, and the rest of the 1000 mm straight to the hub.
# Total turning 360 deg: the clearance (0.45 mm between the 0.89 mm wire and the 1.8 mm lumen) lets the
# wire store up to 2 c Theta = 5.7 mm of path length between tension (inner walls) and compression
# (outer walls). The paper does not give its bench's route; this one reproduces its Figure 3 caption
# (after the pull-back four forward commands leave the tip where it is; with a 90 deg bend instead of
# the U-turn it takes two, through the transfemoral route seven). Give your bench's path here.
# Wire-catheter friction: hydrophilic coating on a PTFE liner in water, within physics.md's 0.01-0.1
# range, static above kinetic (calibrated by issue 13).
#
# Drive (modelling choices, calibrated by issue 13; the paper does not report them): the roller pair
# presses the wire with 5 N in all; polyurethane rollers on a wet hydrophilic wire mu 0.25 / 0.2, so
# the rollers slip above 1.25 N of push (pushing the free wire through this catheter takes ~0.4 N)
# or 0.56 N mm of torque. Stick stiffness: axial 5 N/mm (roller
# rubber and belt), torsional 2e-4 N m/rad for the rotation stage (two rubber contacts of ~500 N/m in
# shear rolling a 0.445 mm radius wire: 2 k r^2), about the 1 m shaft's own GJ/L (1.8e-4 N m/rad).
# 40 mm of wire between the rollers and the Y-connector's hemostasis valve inside a 2.5 mm support
# channel; the valve, lightly closed, drags the wire with 0.04 N.
format: gwtool-setup
version: 1
name: bench_jl35
description: Robot, hemostasis valve and a 6 Fr JL 3.5 guide engaged at a PCI trainer's ostium
catheter:
  name: Heartrail II JL 3.5 6 Fr
  inner_diameter_mm: null
  mu_s: 0.10
  mu_k: 0.07
  segments:
    - straight_mm: 5.0
    - {radius_mm: 15.0, angle_deg: 90.0, toward: [0.0, 0.0, 1.0]}
    - straight_mm: 35.0
    - {radius_mm: 20.0, angle_deg: 90.0, toward: [-1.0, 0.0, 0.0]}
    - straight_mm: 300.0
    - {radius_mm: 75.0, angle_deg: 180.0, toward: [0.0, 1.0, 0.0]}
    - straight_mm: 369.4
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
  tip_stiffness_scale: 1.0
phantom:
  depth_mm: null
