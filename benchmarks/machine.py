"""The machine a benchmark ran on, in one line: figures differ with the CPU and its vector
width (Dr.Jit's LLVM backend runs 16 lanes with AVX-512, 8 with AVX2)."""

from __future__ import annotations

import os
import platform
from pathlib import Path

__all__ = ["machine"]


def machine() -> str:
    """``"AMD EPYC, AVX2 (no AVX-512), 2 cores"``, from ``/proc/cpuinfo`` where there is one."""
    cpuinfo = Path("/proc/cpuinfo")
    fields = {}
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
    name = fields.get("model name") or platform.processor() or platform.machine()
    flags = set(fields.get("flags", "").split())
    if "avx512f" in flags:
        isa = "AVX-512"
    elif "avx2" in flags:
        isa = "AVX2 (no AVX-512)"
    else:
        isa = "neither AVX2 nor AVX-512"
    return f"{name}, {isa}, {os.cpu_count()} cores"
