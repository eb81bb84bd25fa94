"""Timing helpers shared by the benchmark scripts (each runs as its own process, from this folder)."""

from __future__ import annotations

import statistics
import time


def median_wall_cpu(call, repeats: int, warm: bool = True) -> tuple[float, float]:
    """Median wall and CPU (process) time of ``call()`` over ``repeats`` runs [s], after one
    warm-up call unless ``warm`` is False (a call too long to repeat, or one that must be timed cold)."""
    if warm:
        call()
    wall, cpu = [], []
    for _ in range(repeats):
        c, t = time.process_time(), time.perf_counter()
        call()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)
