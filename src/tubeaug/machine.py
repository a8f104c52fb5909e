"""Facts about the machine a process runs on, in one place: CPU model, instruction sets, native
bf16, memory available now, the cores this process may use; and :class:`MachineInfo`, the record
of them (with the numerical libraries' versions) stored next to every result.

Training on the CPU is not bit-reproducible across CPUs of different ISA (the kernels differ),
so every result records the CPU and the ISA extensions that change training kernels (AVX-512,
AVX512-BF16, AMX). Linux facts come from ``/proc``; elsewhere the functions fall back to what
:mod:`platform` and :mod:`os` say (or None where nothing does).
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

#: The ISA extensions recorded in :attr:`MachineInfo.isa`: those that change training kernels.
RECORDED_ISA = ("avx2", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile")
#: A wider list (x86 and Arm) for benchmarks that report what the CPU offers.
REPORTED_ISA = ("avx2", "avx512f", "avx512bw", "avx512vl", "avx512_vnni", "avx512_bf16",
                "amx_tile", "amx_bf16", "amx_fp16", "asimd", "sve", "bf16")
#: The flags (of /proc/cpuinfo or torch's cpuinfo) that mean native bf16 matrix products.
NATIVE_BF16 = ("amx_bf16", "avx512_bf16")
_PACKAGES = ("numpy", "torch", "onnxruntime", "daqp", "tubeaug")


def _cpuinfo(key: str) -> str | None:
    """The value of the first ``key`` line of /proc/cpuinfo (None if there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(key):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_flags() -> frozenset[str]:
    """The CPU's feature flags (Linux /proc/cpuinfo; empty elsewhere)."""
    flags = _cpuinfo("flags")
    if flags is None:
        flags = _cpuinfo("Features")  # Arm's name for the line
    return frozenset(flags.split()) if flags else frozenset()


def cpu_model() -> str:
    """The CPU's model name (Linux /proc/cpuinfo; platform.processor() or the machine type
    elsewhere)."""
    return _cpuinfo("model name") or platform.processor() or platform.machine() or "unknown"


def torch_capabilities() -> Mapping[str, Any]:
    """torch's cpuinfo-based ``torch.cpu.get_capabilities()`` (feature name -> value); empty
    when torch is absent, too old, or does not know the platform. Imports torch."""
    try:
        import torch

        return dict(torch.cpu.get_capabilities())
    except Exception:  # absent or older torch, or a platform its cpuinfo does not know
        return {}


def cpu_isa(names: Iterable[str] = RECORDED_ISA, *, with_torch: bool = False
            ) -> tuple[str, ...]:
    """The extensions among ``names`` (in that order) that the CPU has, by /proc/cpuinfo and,
    with ``with_torch``, also by :func:`torch_capabilities`."""
    flags = set(cpu_flags())
    if with_torch:
        flags |= {k for k, v in torch_capabilities().items() if v is True}
    return tuple(n for n in names if n in flags)


def native_bf16() -> bool:
    """Whether this CPU computes bf16 matrix products natively (x86 AMX-BF16 or AVX512-BF16).

    Asks :func:`torch_capabilities` and falls back to the flags of :func:`cpu_flags`. Not
    ``torch.ops.mkldnn._is_mkldnn_bf16_supported()``: that is true on any AVX-512 CPU, where
    oneDNN emulates bf16 (slower than fp32 there; ``docs/learning.md``).
    """
    caps = torch_capabilities()
    if any(k in caps for k in NATIVE_BF16):
        return any(bool(caps.get(k)) for k in NATIVE_BF16)
    return bool(set(NATIVE_BF16) & cpu_flags())


def available_memory() -> int | None:
    """Bytes of memory available to new allocations now (Linux MemAvailable; None elsewhere)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity; all logical CPUs where there is none).
    A count of cores, not the CPU time they give under load."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class MachineInfo:
    """The machine a result was measured on.

    Attributes:
        cpu: CPU model name.
        cpus: logical CPUs of the machine (not the affinity of the process).
        isa: the extensions among :data:`RECORDED_ISA` it has.
        python: Python version.
        packages: package name -> version ("absent" if not installed).
    """

    cpu: str
    cpus: int
    isa: tuple[str, ...]
    python: str
    packages: dict[str, str] = field(default_factory=dict)

    @classmethod
    def here(cls) -> MachineInfo:
        """This machine, now."""
        versions = {}
        for name in _PACKAGES:
            try:
                versions[name] = metadata.version(name)
            except metadata.PackageNotFoundError:
                versions[name] = "absent"
        return cls(cpu=cpu_model(), cpus=os.cpu_count() or 1, isa=cpu_isa(RECORDED_ISA),
                   python=sys.version.split()[0], packages=versions)

    @property
    def native_bf16(self) -> bool:
        """Whether the CPU computes bf16 natively (AVX512-BF16 or AMX-BF16)."""
        return any(k in self.isa for k in NATIVE_BF16)
