"""The throughput benchmarks' common frame: every configuration (label, workers, batch) runs the
same work from a cold start of its own, the configurations taking turns round after round (the
machine's speed drifts within a run), and the table gives each one's median wall time, its rate
and its ratio to one by one, with issue 16's target for a batch of 4 on 2 cores (≥ 1.8×)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

CONFIGURATIONS = [  # (label, workers, batch)
    ("one by one", 1, 1),
    ("batched, 2 per launch", 1, 2),
    ("batched, 4 per launch", 1, 4),
    ("batched, 8 per launch", 1, 8),
    ("2 processes, 1 per launch", 2, 1),
    ("2 processes, 4 per launch", 2, 4),
]
TARGET = 1.8


def take_turns(run: Callable[[int, int, int], str], rounds: int, count: int, unit: str) -> None:
    """Run ``run(round, workers, batch)`` (it returns the rows it wrote) for every configuration
    in every round, then print the table: ``count`` items (``unit``: "speeds", "samples") per run."""
    walls: dict[tuple[int, int], list[float]] = {(w, b): [] for _, w, b in CONFIGURATIONS}
    reference, same = None, {key: True for key in walls}
    for k in range(rounds):
        for _, workers, batch in CONFIGURATIONS:
            started = time.perf_counter()
            rows = run(k, workers, batch)
            walls[workers, batch].append(time.perf_counter() - started)
            reference = reference or rows
            same[workers, batch] &= rows == reference
    median = {key: statistics.median(values) for key, values in walls.items()}
    base = median[1, 1]
    print(f"{'configuration':28s} {'wall s':>8s} {unit + '/s':>10s} {'ratio':>6s}  same rows  (walls of each round)")
    for label, workers, batch in CONFIGURATIONS:
        wall = median[workers, batch]
        print(f"{label:28s} {wall:8.2f} {count / wall:10.3f} {base / wall:6.2f}  "
              f"{'yes' if same[workers, batch] else 'NO':9s}  ({', '.join(f'{w:.2f}' for w in walls[workers, batch])})")
    rounds_ratios = [one / four for one, four in zip(walls[1, 1], walls[1, 4])]
    ratio = base / median[1, 4]
    print(f"target: a batch of 4 >= {TARGET:g}x one by one: {'met' if ratio >= TARGET else 'missed'} "
          f"({ratio:.2f}x; the rounds' own: {', '.join(f'{r:.2f}' for r in rounds_ratios)})")
