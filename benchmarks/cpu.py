"""This CPU's model and float32 peak FLOP/s, for benchmarks that report the share of peak they reach.

Peak = cores x FLOP per cycle x clock. FLOP per cycle of one core in float32 is 2 (FMA) x SIMD lanes x
FMA pipes: AVX-512 with two FMA units 64, AVX2 + FMA 32, except AMD Zen 1/Zen+ (family 0x17 below
model 0x30: AVX2 split over two 128-bit FMA pipes) 16. The clock is the highest the kernel reports
(cpufreq maximum, else the cpuinfo MHz, which in a VM is often the base clock), so turbo can beat it:
`sgemm_rate` measures what one core really sustains and the share of peak uses the larger of the two.
"""

from __future__ import annotations

import os
import platform
import re
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass
class CpuInfo:
    model: str
    vendor: str
    family: int
    model_number: int
    flags: set[str]
    cores: int
    clock_ghz: float
    clock_source: str

    @property
    def flop_per_cycle(self) -> int:
        """float32 FLOP per cycle and core (FMA = 2 FLOP per lane)."""
        if "avx512f" in self.flags and not (self.vendor == "AuthenticAMD" and self.family < 0x1A):
            return 64  # Intel server cores with two 512-bit FMA units; AMD Zen 4 runs AVX-512 on 256-bit pipes
        if "fma" in self.flags and "avx2" in self.flags:
            if self.vendor == "AuthenticAMD" and self.family == 0x17 and self.model_number < 0x30:
                return 16  # Zen 1 / Zen+: two 128-bit FMA pipes
            return 32
        return 16 if "avx" in self.flags else 8

    @property
    def isa(self) -> str:
        for flag in ("amx_bf16", "avx512_bf16", "avx512f", "avx2", "avx"):
            if flag in self.flags:
                return flag
        return "sse"

    def nominal_peak_gflops(self, cores: int | None = None) -> float:
        return (cores or self.cores) * self.flop_per_cycle * self.clock_ghz

    def describe(self) -> str:
        extras = [f for f in ("avx2", "fma", "avx512f", "avx512_bf16", "amx_bf16") if f in self.flags]
        return (f"{self.model} (family {self.family:#x} model {self.model_number:#x}, {self.cores} cores, "
                f"{' '.join(extras)}; {self.flop_per_cycle} float32 FLOP/cycle/core, {self.clock_ghz:.2f} GHz "
                f"from {self.clock_source})")


def cpu_info() -> CpuInfo:
    """Read /proc/cpuinfo (Linux); elsewhere only the model string and core count are known."""
    fields: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            key = key.strip()
            if key and key not in fields:
                fields[key] = value.strip()
    except OSError:
        pass
    model = fields.get("model name") or platform.processor() or platform.machine()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    clock, source = float(fields.get("cpu MHz", "0") or 0) / 1000.0, "/proc/cpuinfo MHz"
    try:
        clock, source = int(Path("/sys/devices/system/cpu/cpu0/cpufreq/cpuinfo_max_freq").read_text()) / 1e6, "cpufreq max"
    except (OSError, ValueError):
        named = re.search(r"@\s*([\d.]+)\s*GHz", model)
        if named and float(named.group(1)) > clock:
            clock, source = float(named.group(1)), "model name"
    return CpuInfo(
        model=model,
        vendor=fields.get("vendor_id", ""),
        family=int(fields.get("cpu family", "0") or 0),
        model_number=int(fields.get("model", "0") or 0),
        flags=set(fields.get("flags", "").split()),
        cores=cores,
        clock_ghz=clock,
        clock_source=source,
    )


def sgemm_rate(seconds: float = 0.5, n: int = 1024) -> float:
    """float32 GFLOP per CPU-second of one thread multiplying n x n matrices (close to one core's FMA peak)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        a, b = torch.rand(n, n), torch.rand(n, n)
        a @ b
        c0, k = time.process_time(), 0
        while time.process_time() - c0 < seconds:
            a @ b
            k += 1
        return 2 * n**3 * k / (time.process_time() - c0) / 1e9
    finally:
        torch.set_num_threads(threads)
