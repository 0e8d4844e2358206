"""A run's size before it starts: steps, DOFs and the memory its arrays and histories take,
against the memory this machine has (numpy only; the model checks it before any work)."""

from __future__ import annotations

import os
from dataclasses import dataclass

from . import layout as L

#: the kernels count steps in 32-bit integers
MAX_STEPS = 2**31 - 1
#: how many steps of history one kernel launch buffers at most (see tikwrc.integrator)
CHUNK_CAPACITY = 20000


@dataclass(frozen=True)
class RunSize:
    """Steps, DOFs and bytes of one run (``batch`` samples advanced together)."""

    steps: int
    dofs: int
    batch: int
    history_bytes: int
    array_bytes: int

    @property
    def total_bytes(self) -> int:
        return self.history_bytes + self.array_bytes

    def describe(self) -> str:
        return (f"{self.steps:,} steps, {self.dofs:,} DOFs, about {format_bytes(self.total_bytes)} of memory "
                f"({format_bytes(self.history_bytes)} of histories, {format_bytes(self.array_bytes)} of solver arrays)")


def format_bytes(count: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB", "PB"):
        if abs(count) < 1000.0 or unit == "PB":
            return f"{count:.0f} {unit}" if unit == "B" else f"{count:.3g} {unit}"
        count /= 1000.0
    return f"{count:.3g} EB"  # pragma: no cover


def estimate(n_dof: int, n_bridge_dof: int, n_axles: int, n_probes: int, n_wheels: int, steps: int,
             batch: int = 1, modal: bool = False) -> RunSize:
    """The memory a run holds at its peak: every history row twice (the chunks and the merged
    arrays), the kernels' vectors, bands, factors and history buffer, per sample of the batch."""
    channels = L.history_channels(n_probes, n_wheels)
    rows = steps + 1
    # the chunks and their concatenation, plus the post-processing's filtered copies of the probes
    history = batch * rows * 8 * (2 * channels + 3 * n_probes)
    per_sample = 8 * (len(L.VECTORS) * n_dof + 9 * (n_bridge_dof + 3) + min(steps, CHUNK_CAPACITY) * channels
                      + n_axles * (L.N_AXW + L.N_AXS))
    if modal:
        per_sample += 8 * n_axles * n_bridge_dof
    shared = 8 * 16 * (n_bridge_dof + 3)
    return RunSize(steps=steps, dofs=n_dof, batch=batch, history_bytes=history,
                   array_bytes=batch * per_sample + shared)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None
