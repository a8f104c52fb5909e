"""The machine a result was measured on: CPU model and the instruction sets that change training
kernels (AVX-512, AVX512-BF16, AMX), and the versions of the numerical libraries.

Training on the CPU is not bit-reproducible across CPUs of different ISA (the kernels differ),
so every result records this next to its numbers.
"""

from __future__ import annotations

import os
import platform
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

_FLAGS = ("avx2", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile")
_PACKAGES = ("numpy", "torch", "onnxruntime", "daqp", "tubeaug")


def cpu_flags() -> frozenset[str]:
    """The CPU's feature flags (Linux /proc/cpuinfo; empty elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def cpu_model() -> str:
    """The CPU's model name (Linux /proc/cpuinfo; platform.processor() elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


@dataclass(frozen=True)
class MachineInfo:
    """Attributes: CPU model, logical CPUs, the ISA flags among :data:`_FLAGS` it has, Python
    and package versions (name -> version)."""

    cpu: str
    cpus: int
    isa: tuple[str, ...]
    python: str
    packages: dict[str, str] = field(default_factory=dict)

    @classmethod
    def here(cls) -> MachineInfo:
        flags = cpu_flags()
        versions = {}
        for name in _PACKAGES:
            try:
                versions[name] = metadata.version(name)
            except metadata.PackageNotFoundError:
                versions[name] = "absent"
        return cls(cpu=cpu_model(), cpus=os.cpu_count() or 1,
                   isa=tuple(f for f in _FLAGS if f in flags),
                   python=sys.version.split()[0], packages=versions)

    @property
    def native_bf16(self) -> bool:
        """Whether the CPU computes bf16 natively (AVX512-BF16 or AMX-BF16)."""
        return "avx512_bf16" in self.isa or "amx_bf16" in self.isa
