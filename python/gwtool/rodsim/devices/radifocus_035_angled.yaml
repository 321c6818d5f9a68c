# Terumo Radifocus Guide Wire M, 0.035 in (0.89 mm), angled tip, standard stiffness: the paper's wire
# (Kweon et al., "Deep reinforcement learning for guidewire navigation in coronary artery phantom",
# robot section: "Terumo Radifocus 0.035", pre-angled tip, 0.4 mm / 33 deg commands).
#
# Construction (Terumo product literature for Radifocus / Glidewire): superelastic nitinol core,
# polyurethane jacket loaded with tungsten for radiopacity, hydrophilic (M) coating; the core is
# ground down (tapered) over the distal few centimetres, which is what makes the tip floppy.
# Terumo does not publish core diameters; the values below are modelling choices, bounded by:
#  - outer diameter 0.035 in = 0.889 mm -> contact radius 0.445 mm everywhere;
#  - nitinol (austenite) E = 40-75 GPa, density 6450 kg/m^3, nu = 0.33 (ASTM F2063 / manufacturer
#    data sheets, e.g. Fort Wayne Metals Nitinol #1; physics.md): we use E = 50 GPa, G = E/(2(1+nu));
#  - shaft: 0.56 mm core -> EI = 2.4e-4 N m^2, i.e. an effective flexural modulus of 7.9 GPa over the
#    0.89 mm section, below the 9.5 GPa Harrison et al. measured for a plain Amplatz wire (J Endovasc
#    Ther 2011;18:797-801, "Guidewire stiffness: what's in a name?"), as a hydrophilic
#    "standard" wire is softer than an Amplatz;
#  - "standard" flexible length 3 cm: floppy tip core 0.16 mm (EI ~ 3e-6 N m^2 with the jacket,
#    about 80x softer than the shaft), a 50 mm taper to the shaft core;
#  - polyurethane jacket E ~ 0.05 GPa (polyurethanes 0.01-0.1 GPa), tungsten-filled density ~3000
#    kg/m^3 (assumed);
#  - hydrophilic coating in water: mu of order 0.01-0.1 (physics.md; lubricious-coating literature),
#    static above kinetic: mu_s = 0.08, mu_k = 0.05.
#  - the angled tip: about 45 deg formed over ~3 mm, 2 mm straight stub (measured by eye on the
#    product's tip; adjust per wire).
name: radifocus_035_angled
description: Terumo Radifocus 0.035 in (0.89 mm) angled hydrophilic nitinol guidewire, standard stiffness
tip_angle_deg: 45.0
bend_length_mm: 3.0
tip_straight_mm: 2.0
length_mm: 200.0          # simulated distal length; the rest runs straight in the catheter
tip_spacing_mm: 1.0
shaft_spacing_mm: 5.0
fine_length_mm: 25.0
growth: 1.3
segments:
  - name: floppy tip
    length_mm: 30.0
    outer_radius_mm: 0.445
    core_radius_mm: 0.08
    E_GPa: 50.0
    nu: 0.33
    jacket_E_GPa: 0.05
    core_density: 6450.0
    jacket_density: 3000.0
    mu_s: 0.08
    mu_k: 0.05
  - name: taper
    length_mm: 50.0
    outer_radius_mm: 0.445
    core_radius_mm: 0.08
    core_radius_end_mm: 0.28
    E_GPa: 50.0
    nu: 0.33
    jacket_E_GPa: 0.05
    core_density: 6450.0
    jacket_density: 3000.0
    mu_s: 0.08
    mu_k: 0.05
  - name: core shaft
    outer_radius_mm: 0.445
    core_radius_mm: 0.28
    E_GPa: 50.0
    nu: 0.33
    jacket_E_GPa: 0.05
    core_density: 6450.0
    jacket_density: 3000.0
    mu_s: 0.08
    mu_k: 0.05
