"""How a sweep's points are cut into engine batches and spread over an executor.

Points that share a kernel (``driver.geometry_key``) run together, ``batch_size`` at a time, on
any ``concurrent.futures``-style executor or a ``dask.distributed.Client``.
"""

from __future__ import annotations

import os
import time as _time
from collections.abc import Callable, Mapping, Sequence

BATCH_PER_CORE = 8
"""Default systems per engine per CPU core. The engine hands systems to threads dynamically
(one system per task, block_dim = 1), but every chunk of frames ends with all threads waiting
for the slowest system, so one system per core wastes the time the cheaper one waits. Measured
on 2 cores (16 Fig. 4 (a) points, 1.5 s each, two rounds): 2 systems per batch 14.9 / 15.0 s,
4: 14.0 / 13.9, 8: 12.9 / 12.8, 16: 12.3 / 12.1 (docs/performance.md#reuse-and-batches)."""

def default_batch_size(executor=None) -> int:
    """``sweep``'s and ``adaptive_sweep``'s default batch size [-]: ``BATCH_PER_CORE`` x the CPU
    cores when the batches run here, the CPU cores when an executor runs them (its workers
    share the batches out, so more tasks keep more of them busy)."""
    cores = os.cpu_count() or 1
    return cores if executor is not None else BATCH_PER_CORE * cores

def balanced_batches(members: Sequence, batch_size: int) -> list[list]:
    """``members`` cut, in order, into the fewest batches of at most ``batch_size``, of
    nearly equal size (sizes differ by at most one): 17 points at 16 per batch are 9 + 8,
    not 16 + 1, so no batch leaves a core idle for a whole batch."""
    members = list(members)
    if not members:
        return []
    count = -(-len(members) // batch_size)
    base, extra = divmod(len(members), count)
    out, start = [], 0
    for k in range(count):
        size = base + (k < extra)
        out.append(members[start:start + size])
        start += size
    return out

def geometry_batches(items: Sequence, config_of: Callable, batch_size: int) -> list[list]:
    """``items`` grouped by geometry (one engine per geometry: ``driver.geometry_key`` of
    ``config_of(item)``), in order, each group cut by ``balanced_batches``."""
    from ..simulation.driver import geometry_key

    groups: dict = {}
    for item in items:
        groups.setdefault(geometry_key(config_of(item)), []).append(item)
    return [b for members in groups.values() for b in balanced_batches(members, batch_size)]

def run_batches(batches, configs_of: Callable, runner: Callable, options: Mapping, executor,
                finish: Callable) -> None:
    """Run every batch (``runner(configs_of(batch), **options)``) here, one after the other, or
    on ``executor`` (configs sent as dicts), and call ``finish(batch, records)`` as each one
    completes (in completion order with an executor)."""
    if executor is None:
        for batch in batches:
            finish(batch, runner(configs_of(batch), **options))
        return
    futures = [(batch, executor.submit(runner, [c.to_dict() for c in configs_of(batch)],
                                       **options)) for batch in batches]
    while futures:
        waiting = []
        for batch, fut in futures:
            if fut.done():
                finish(batch, fut.result())
            else:
                waiting.append((batch, fut))
        futures = waiting
        if futures:
            _time.sleep(0.05)
