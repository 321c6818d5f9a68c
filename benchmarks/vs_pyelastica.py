"""rodsim against PyElastica on physics.md case 1: a 0.2 m nitinol cantilever sagging under its weight.

50 elements, one simulated second from the straight rod to rest, measured side by side in one run.
PyElastica (explicit Cosserat, position Verlet) needs dt ~ 2e-7 s for this wire and a linear damper
to come to rest; rodsim takes backward-Euler steps of `--dt` (numerical damping w^2 h / 2 brings it
to rest). Tip errors are against Euler-Bernoulli q L^4 / (8 EI) = 4.9995 mm.
`--pyelastica-window S` simulates only S seconds of PyElastica and extrapolates its wall time to
one second (printed as such). Last line:
`ratio=<x> rodsim_s=<s> pyelastica_s=<s> rodsim_err=<rel> pyelastica_err=<rel>`; target ratio >= 1000.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

L, R, E, NU, RHO, G = 0.2, 0.45e-3, 50e9, 0.33, 6450.0, 9.81
N_ELEMENTS = 50
EI = E * math.pi * R**4 / 4.0
Q = RHO * math.pi * R**2 * G
DELTA_EB = Q * L**4 / (8.0 * EI)  # 4.9995 mm


def run_rodsim(t_end: float, dt: float) -> tuple[float, float]:
    """(wall seconds, tip deflection m): clamped with a short ghost edge (h/100) behind the wall, so the
    clamp keeps its turning vertex without moving the effective clamp (as in tests/test_rodsim_validation.py)."""
    from gwtool.rodsim import RodDescription, SimParams, Simulator

    h = L / N_ELEMENTS * 1e3
    x = np.zeros((N_ELEMENTS + 2, 3))
    x[1:, 0] = np.arange(0, N_ELEMENTS + 1) * h
    x[0, 0] = -0.01 * h
    m = N_ELEMENTS + 1
    i = math.pi * R**4 / 4.0
    full = lambda v: np.full(m, float(v))  # noqa: E731
    desc = RodDescription(rest_positions_mm=x, radius_mm=full(R * 1e3), EI=full(E * i),
                          GJ=full(E / (2 * (1 + NU)) * 2 * i), EA=full(E * math.pi * R**2), density=full(RHO),
                          mu_s=full(0.0), mu_k=full(0.0))
    steps = int(round(t_end / dt))
    t0 = time.perf_counter()
    sim = Simulator(desc, SimParams(dt=dt, gravity=(0.0, -G, 0.0)))
    sim.clamp(nodes=[0, 1], twist_edges=[0])
    sim.step(steps)
    wall = time.perf_counter() - t0
    return wall, -(sim.positions[-1, 1] - sim.positions[1, 1]) * 1e-3


def run_pyelastica(t_end: float, dt: float, damping: float) -> tuple[float, float]:
    """(wall seconds of the time loop, tip deflection m) for PyElastica's CosseratRod, clamped at node 0."""
    import elastica as ea

    class Cantilever(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    sim = Cantilever()
    rod = ea.CosseratRod.straight_rod(N_ELEMENTS, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                                      L, R, RHO, youngs_modulus=E, shear_modulus=E / (2 * (1 + NU)))
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=np.array([0.0, -G, 0.0]))
    # uniform_damping_constant is a rate (1/s) for every node; the deprecated `damping_constant` is not
    # divided by the (tiny) nodal mass and freezes this thin wire in place.
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=damping, time_step=dt)
    sim.finalize()
    steps = int(round(t_end / dt))
    t0 = time.perf_counter()
    ea.integrate(ea.PositionVerlet(), sim, t_end, steps, progress_bar=False)
    wall = time.perf_counter() - t0
    return wall, -float(rod.position_collection[1, -1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", type=float, default=1e-2, help="rodsim backward-Euler step (s)")
    parser.add_argument("--pyelastica-dt", type=float, default=2e-7)
    parser.add_argument("--pyelastica-damping", type=float, default=40.0, help="uniform linear damping rate (1/s): amplitude decays as exp(-rate t / 2)")
    parser.add_argument("--pyelastica-window", type=float, default=1.0,
                        help="simulated seconds of PyElastica actually run (wall time extrapolated to 1 s)")
    args = parser.parse_args()

    run_rodsim(0.05, args.dt)  # warm caches / first-call costs
    rodsim_s, rodsim_d = run_rodsim(1.0, args.dt)
    rodsim_err = abs(rodsim_d - DELTA_EB) / DELTA_EB
    print(f"rodsim    : dt={args.dt:g} s, {int(round(1.0 / args.dt))} steps, wall {rodsim_s:.4f} s, "
          f"tip {rodsim_d * 1e3:.4f} mm, error vs Euler-Bernoulli {rodsim_err:.2e}")

    run_pyelastica(2000 * args.pyelastica_dt, args.pyelastica_dt, args.pyelastica_damping)  # numba JIT warm-up
    window = min(1.0, args.pyelastica_window)
    pe_wall, pe_d = run_pyelastica(window, args.pyelastica_dt, args.pyelastica_damping)
    pyelastica_s = pe_wall / window
    extrapolated = window < 1.0
    pe_err = abs(pe_d - DELTA_EB) / DELTA_EB
    note = (f" (EXTRAPOLATED from a {window:g} s window: tip not at rest, its error is of that window)"
            if extrapolated else "")
    print(f"pyelastica: dt={args.pyelastica_dt:g} s, {int(round(window / args.pyelastica_dt))} steps, "
          f"wall {pe_wall:.2f} s for {window:g} s -> {pyelastica_s:.2f} s per simulated second{note}, "
          f"tip {pe_d * 1e3:.4f} mm, error vs Euler-Bernoulli {pe_err:.2e}")
    ratio = pyelastica_s / rodsim_s
    print(f"speed ratio pyelastica/rodsim = {ratio:.0f} (target >= 1000 with rodsim error <= pyelastica error)")
    print(f"ratio={ratio:.0f} rodsim_s={rodsim_s:.4f} pyelastica_s={pyelastica_s:.2f} "
          f"rodsim_err={rodsim_err:.2e} pyelastica_err={pe_err:.2e}")


if __name__ == "__main__":
    main()
