# Solid, uniform, straight 0.89 mm nitinol rod: the reference wire of physics.md's public validation
# cases (E = 50 GPa, nu = 0.33, rho = 6450 kg/m^3 -> EI = 1.540e-3 N m^2, GJ = 1.158e-3 N m^2).
# Not a clinical device: use it to check the simulator against analytic results.
name: uniform_nitinol_089
description: Uniform solid nitinol rod, 0.89 mm, straight (validation reference)
tip_angle_deg: 0.0
length_mm: 200.0
tip_spacing_mm: 4.0
shaft_spacing_mm: 4.0
fine_length_mm: 0.0
segments:
  - name: solid
    outer_radius_mm: 0.445
    E_GPa: 50.0
    nu: 0.33
    core_density: 6450.0
    mu_s: 0.1
    mu_k: 0.1
