"""Soak: random robot commands for the default device in a branching 2D lumen stay inside, finite and flat in memory.

Two models of the same device: the distal 200 mm driven at its base (20,000 commands in CI, about
50 s with the checks on the shared 2-core dev machine, 100,000 with GWTOOL_FULL=1) and the whole wire
from the rollers (the default; 1,000 in CI, about 50 s, 20,000 with GWTOOL_FULL=1).
GWTOOL_SOAK_SECONDS optionally stops the run early by wall time (the count reached is printed and at
least 300 must run). Every command the node positions are checked against an independent SDF (scipy
distance transform of the mask + exact catheter tube): no node
may leave the free space by more than 10 % of the wire radius.
"""

from __future__ import annotations

import os
import time
import tracemalloc

import numpy as np
import pytest

from rodsim_branching_lumen import (CATHETER_INNER_DIAMETER_MM, DEPTH_MM, MM_PER_PX, FreeSpaceSDF,
                                    branching_mask, catheter_path_mm)

from gwtool.rodsim import Catheter, Command, Device, Lumen2D, Wire

FULL = os.environ.get("GWTOOL_FULL") == "1"
COMMANDS = {"distal": 100_000 if FULL else 20_000, "whole": 20_000 if FULL else 1_000}
TIME_BUDGET_S = float(os.environ.get("GWTOOL_SOAK_SECONDS", "inf"))
MAX_INSERTED_MM = 60.0


def rss_mb() -> float:
    """Current resident set size in MiB (Linux /proc)."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def random_commands(rng: np.random.Generator, inserted_mm: float) -> Command:
    """A biased random walk over the paper's actions: forward 0.4 mm, backward 0.4 mm, rotate +-33 deg."""
    u = rng.random()
    if inserted_mm >= MAX_INSERTED_MM or (0.45 <= u < 0.7 and inserted_mm > 0.4):
        return Command(advance_mm=-0.4, rotate_deg=0.0)
    if u < 0.45 or inserted_mm <= 0.4:
        return Command(advance_mm=0.4, rotate_deg=0.0)
    return Command(advance_mm=0.0, rotate_deg=33.0 if u < 0.85 else -33.0)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["distal", "whole"])
def test_soak_random_commands_branching_lumen(model):
    N_COMMANDS = int(os.environ.get("GWTOOL_SOAK_COMMANDS", COMMANDS[model]))
    MIN_COMMANDS = N_COMMANDS if TIME_BUDGET_S == float("inf") else 300
    mask = branching_mask()
    cath_path = catheter_path_mm()
    dev = Device.default()
    wire = Wire(dev, Lumen2D(mask, MM_PER_PX, DEPTH_MM),
                Catheter(cath_path, inner_diameter_mm=CATHETER_INNER_DIAMETER_MM), tip_offset_mm=0.0, seed=0,
                length_mm=200.0 if model == "distal" else None)
    sdf = FreeSpaceSDF(mask, MM_PER_PX, DEPTH_MM, cath_path, 0.5 * CATHETER_INNER_DIAMETER_MM)
    radius = dev.outer_radius_mm
    limit = 0.1 * radius
    rng = np.random.default_rng(12345)

    worst, worst_at, sim_errors, max_tip_x = -np.inf, -1, 0, -np.inf
    rss_ref = traced_ref = None
    ref_at = min(N_COMMANDS // 10, 100)
    tracemalloc.start()
    t0 = time.perf_counter()
    done = 0
    for k in range(N_COMMANDS):
        if k > MIN_COMMANDS and time.perf_counter() - t0 > TIME_BUDGET_S:
            break
        wire.step(random_commands(rng, wire.inserted_mm))
        x = wire.positions
        assert np.all(np.isfinite(x)), f"non-finite positions after command {k}"
        if model == "whole":
            # The whole wire's catheter is the set-up's 3D path (out of the image plane before the
            # ostium) and its shaft runs back to the rollers: check the part beyond the catheter's tip.
            x = x[int(np.argmin(np.linalg.norm(x - wire.catheter.path_mm[-1], axis=1))) + 1:]
        excess = float((radius - sdf(x)).max())
        if excess > worst:
            worst, worst_at = excess, k
        sim_errors += bool(wire.flags.sim_error)
        max_tip_x = max(max_tip_x, float(x[-1, 0]))
        if k == ref_at:
            rss_ref, traced_ref = rss_mb(), tracemalloc.get_traced_memory()[0]
        done = k + 1
    elapsed = time.perf_counter() - t0
    traced_end = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    rss_end = rss_mb()
    print(f"soak: {done} of {N_COMMANDS} commands in {elapsed:.1f} s ({done / elapsed:.0f}/s incl. checks); "
          f"worst penetration {worst * 1e3:.1f} um at command {worst_at} (limit {limit * 1e3:.1f} um); "
          f"sim_error flags {sim_errors}; tip reached x = {max_tip_x:.1f} mm; "
          f"RSS {rss_ref:.1f} -> {rss_end:.1f} MiB; traced {traced_ref / 1e3:.0f} -> {traced_end / 1e3:.0f} kB")
    assert done >= MIN_COMMANDS
    assert worst <= limit
    assert sim_errors == 0
    assert max_tip_x > 25.0  # the wire really got past the bifurcation
    assert rss_end - rss_ref < 10.0
    assert traced_end - traced_ref < 256e3
