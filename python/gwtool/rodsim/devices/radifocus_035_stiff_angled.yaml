# Stiff-shaft variant of radifocus_035_angled.yaml: 0.64 mm core (assumed), same tip; see that file for sources.
name: radifocus_035_stiff_angled
description: Terumo Radifocus 0.035 in stiff-shaft angled guidewire (0.64 mm core, EI 4.1e-4 N m^2)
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
    core_radius_end_mm: 0.32
    E_GPa: 50.0
    nu: 0.33
    jacket_E_GPa: 0.05
    core_density: 6450.0
    jacket_density: 3000.0
    mu_s: 0.08
    mu_k: 0.05
  - name: core shaft
    outer_radius_mm: 0.445
    core_radius_mm: 0.32
    E_GPa: 50.0
    nu: 0.33
    jacket_E_GPa: 0.05
    core_density: 6450.0
    jacket_density: 3000.0
    mu_s: 0.08
    mu_k: 0.05
