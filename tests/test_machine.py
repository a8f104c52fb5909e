"""Machine facts, from the one module that reads them: CPU flags and ISA, native bf16, memory
available, the cores a process may use, and the record stored with every result."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tubeaug import machine
from tubeaug.io import read_json, write_json
from tubeaug.machine import (
    RECORDED_ISA,
    REPORTED_ISA,
    MachineInfo,
    available_cores,
    available_memory,
    cpu_isa,
    cpu_model,
)

LINUX = Path("/proc/meminfo").is_file()


def test_isa_lists_are_ordered_subsets_of_the_flags(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(machine, "cpu_flags", lambda: frozenset({"sse2", "amx_bf16", "avx2"}))
    assert cpu_isa(RECORDED_ISA) == ("avx2", "amx_bf16")
    monkeypatch.setattr(machine, "torch_capabilities", lambda: {"sve": True, "asimd": False})
    assert cpu_isa(REPORTED_ISA, with_torch=True) == ("avx2", "amx_bf16", "sve")
    assert cpu_isa(REPORTED_ISA) == ("avx2", "amx_bf16")  # torch asked only when told
    info = MachineInfo.here()
    assert info.isa == ("avx2", "amx_bf16") and info.native_bf16


def test_native_bf16_falls_back_to_the_flags(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(machine, "torch_capabilities", lambda: {})
    monkeypatch.setattr(machine, "cpu_flags", lambda: frozenset({"avx512f"}))
    assert not machine.native_bf16()
    monkeypatch.setattr(machine, "cpu_flags", lambda: frozenset({"avx512f", "avx512_bf16"}))
    assert machine.native_bf16()
    # torch's answer, when it has one, wins over the flags
    monkeypatch.setattr(machine, "torch_capabilities", lambda: {"amx_bf16": False,
                                                                "avx512_bf16": False})
    assert not machine.native_bf16()


@pytest.mark.skipif(not LINUX, reason="no /proc")
def test_memory_and_cores_of_this_process() -> None:
    avail = available_memory()
    total_kb = int(next(line for line in Path("/proc/meminfo").read_text().splitlines()
                        if line.startswith("MemTotal:")).split()[1])
    assert avail is not None and 0 < avail <= total_kb * 1024
    assert 1 <= available_cores() == len(os.sched_getaffinity(0)) <= (os.cpu_count() or 1)
    assert cpu_model() and cpu_model() != "unknown"


def test_machine_info_round_trips_as_json(tmp_path: Path) -> None:
    info = MachineInfo.here()
    assert read_json(write_json(tmp_path / "m.json", info), MachineInfo) == info
    assert info.packages["numpy"] != "absent" and info.cpus >= 1
