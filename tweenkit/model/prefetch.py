"""Training batches drawn in worker processes while the network trains (``[train] samplers``).

Drawing a batch (windows, augmentation, input curves: :class:`tweenkit.model.data.WindowSampler`)
is numpy work on one core, 0.085 s of a 0.65 s step on two cores; on a GPU or a many-core
machine the network's step is shorter and would wait for it. Worker n draws from its own
sampler, seeded ``seed + n * WORKER_SEEDS`` (far from the seeds other DDP ranks and resumed runs
start at, one apart); the ``DataLoader`` takes their batches in turn, so a run's stream of
batches is the same every time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import torch
from torch.utils.data import DataLoader, IterableDataset, get_worker_info

from tweenkit.model.data import Batch, WindowSampler

WORKER_SEEDS = 1_000_000  # worker n's sampler seed: the run's + n times this


class _Windows(IterableDataset):
    def __init__(self, make_sampler: Callable[[int], WindowSampler], batch: int, seed: int):
        self.make_sampler, self.batch, self.seed = make_sampler, batch, seed

    def __iter__(self) -> Iterator[Batch]:
        worker = get_worker_info()
        torch.set_num_threads(1)  # a worker's work is numpy's, on one core; the trainer's threads are the network's
        sampler = self.make_sampler(self.seed + WORKER_SEEDS * (worker.id if worker else 0))
        while True:
            yield sampler.sample(self.batch)


def _as_drawn(batch: Batch) -> Batch:
    return batch


def prefetched(make_sampler: Callable[[int], WindowSampler], batch: int, seed: int, workers: int) -> Iterator[Batch]:
    """An endless stream of batches of ``batch`` windows from ``workers`` processes, each with the
    sampler ``make_sampler(seed + n * WORKER_SEEDS)`` for worker n (a picklable callable)."""
    loader = DataLoader(_Windows(make_sampler, batch, seed), batch_size=None, num_workers=workers, collate_fn=_as_drawn)
    yield from loader
