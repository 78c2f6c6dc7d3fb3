"""Running a batch's files on a Dask cluster (``--scheduler``; the extra ``tweenkit[dask]``).

``--scheduler local:N`` starts a ``LocalCluster`` of N one-thread worker processes for the
command and closes it after; ``--scheduler tcp://host:8786`` uses a running scheduler
(``dask scheduler`` and ``dask worker ... --nthreads 1``, dask-kubernetes, dask-jobqueue).
This module knows nothing of what a file's task is: :func:`run_on` runs ``fn(job)`` for each
job and hands each result to the caller as it arrives. Workers read and write the files
themselves, so they must see the same paths as this machine (a shared filesystem):
:func:`check_visible` asks one worker before anything runs.
"""

from __future__ import annotations

import itertools
import logging
import os
import pickle
import queue
import re
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tweenkit.errors import UsageError, require_extra

LOCAL = re.compile(r"^local(?::(\d+))?$")
CONNECT_TIMEOUT_S = 10
CANCEL_WAIT_S = 30  # after Ctrl-C: how long files under way get to stop at their next check
DIED = "the worker processing it died"
FLAG_POLL_S = 0.5
PROGRESS_S = 0.5  # how often finished files are collected for the progress bar
CHUNK = 16

# A local cluster's scheduler hands a task whose worker died straight back to run_on, which runs the
# file the worker died on once more on its own and the task's other files again; each worker holds
# one task at a time, so a death touches only the task it was on.
# The machinery's own upkeep takes CPU time from the files on the machine they run on: Dask's
# statistical profiler samples every worker thread's stack every 10 ms, every process wakes 50
# times a second to see whether its event loop is stuck, memory is looked at 10 times a second,
# and the scheduler weighs moving tasks between workers 10 times a second (with one task per
# worker at a time there is nothing to move). Off, or slower, here. And a nanny starts its
# worker with MALLOC_TRIM_THRESHOLD_=65536, which stops glibc from raising its mmap threshold as
# it does by default: every array of 128 kB or more is then mapped and unmapped afresh, page
# faults and all (SLERP files in one process: 6% longer; 2,902 files on a local cluster of two:
# 8-10% longer). Unset here (None unsets it).
LOCAL_CONFIG = {
    "distributed.scheduler.allowed-failures": 0,
    "distributed.scheduler.worker-saturation": 1.0,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing": False,
    "distributed.nanny.pre-spawn-environ": {
        "MALLOC_TRIM_THRESHOLD_": None,
        "OMP_NUM_THREADS": 1,
        "MKL_NUM_THREADS": 1,
        "OPENBLAS_NUM_THREADS": 1,
    },
}


def tuning_environment() -> dict[str, str]:
    """LOCAL_CONFIG as the environment variables that give a ``dask scheduler`` or ``dask worker``
    started by hand the same settings."""
    return {"DASK_" + key.upper().replace(".", "__").replace("-", "_"): str(value) for key, value in LOCAL_CONFIG.items()}


def parse(spec: str) -> tuple[str, int | None]:
    """``local:N`` -> ("local", N) (N None: the CPU count); an address -> (address, None)."""
    m = LOCAL.match(spec.strip())
    if m:
        n = int(m[1]) if m[1] else os.cpu_count() or 1
        if n < 1:
            raise UsageError(f"--scheduler {spec!r}: a local cluster needs at least one worker")
        return "local", n
    if not re.match(r"^[a-z]+://[^\s]+$", spec.strip()) and ":" not in spec:
        raise UsageError(f"--scheduler takes a Dask scheduler's address (tcp://host:8786) or local:N, not {spec!r}")
    return spec.strip(), None


def local_cluster(workers: int) -> Any:
    """A ``LocalCluster`` of ``workers`` one-thread processes on 127.0.0.1, quiet; its HTTP server on
    a free port (the dashboard, where bokeh is installed)."""
    import dask
    from distributed import LocalCluster

    with dask.config.set(LOCAL_CONFIG):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=":0",
            silence_logs=logging.ERROR,
            env={"OMP_NUM_THREADS": "1"},
        )


@contextmanager
def connect(spec: str) -> Iterator[Any]:
    """A ``distributed.Client`` for ``--scheduler spec``, closed (with a local cluster) on leaving."""
    require_extra("distributed", "dask", "--scheduler")
    from distributed import Client

    address, n = parse(spec)
    if address == "local":
        cluster = local_cluster(n)
        client = Client(cluster)
    else:
        cluster = None
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as e:
            raise UsageError(
                f"cannot reach the Dask scheduler at {address} ({str(e).splitlines()[0] if str(e) else type(e).__name__})"
            ) from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@contextmanager
def connected(spec: str | None) -> Iterator[Any]:
    """:func:`connect` for ``--scheduler spec``; None (no client) without one."""
    if not spec:
        yield None
        return
    with connect(spec) as client:
        yield client


def _exists(path: str) -> bool:
    return Path(path).exists()


def check_visible(client: Any, path: Path) -> None:
    """Raise a one-line error unless a worker sees ``path`` (the first input) as this machine does."""
    if path.exists() and not client.submit(_exists, str(path), pure=False).result():
        raise UsageError(f"the Dask workers cannot see {path}: give paths on a filesystem they share with this machine")


class Flag:
    """A cancellation flag for :mod:`tweenkit.cancel` that a worker reads from the scheduler, at most
    every FLAG_POLL_S (a file looks at it several times; asking each time slowed short files)."""

    _seen: dict[str, tuple[float, bool]] = {}  # name -> (when asked, answer), per worker process

    def __init__(self, name: str):
        self.name = name

    def is_set(self) -> bool:
        from distributed import Event

        when, answer = self._seen.get(self.name, (-FLAG_POLL_S, False))
        if not answer and time.monotonic() - when >= FLAG_POLL_S:
            answer = Event(self.name).is_set()
            self._seen[self.name] = (time.monotonic(), answer)
        return answer


def _run_chunk(fn: Callable[[Any, str], Any], name: str, jobs: list[Any]) -> None:
    """``fn(job, name)`` for each job in turn, on a worker. Each result is sent on as soon as it is
    made (an event of topic ``name``, on the worker's stream to the scheduler, ahead of the task's
    end), so the first job of a dead worker's task without one is the job it died on."""
    from distributed import get_worker

    worker = get_worker()
    for job in jobs:
        try:
            worker.log_event(name, (job.index, True, pickle.dumps(fn(job, name))))
        except Exception as e:  # a bug, not a bad file: this file fails, the others go on
            worker.log_event(name, (job.index, False, f"{type(e).__name__}: {e}"))


def chunk_size(files: int, threads: int) -> int:
    """Files per task: about eight tasks per worker thread, at most CHUNK (a task costs the
    scheduler a few milliseconds; a short file takes about twenty)."""
    return max(1, min(CHUNK, -(-files // max(1, threads * 8))))


def run_on(
    client: Any,
    fn: Callable[[Any, str], Any],
    jobs: Sequence[Any],
    done: Callable[[Any, Any], None],
    lost: Callable[[Any, str], None],
    cleanup: Callable[[Any], None],
    again: Callable[[Any], Any] = lambda job: job,
) -> None:
    """Run ``fn(job, flag_name)`` for each job on the cluster, a few jobs per task; ``done(job, result)``
    for each as it finishes, ``lost(job, why)`` for one that raised, or whose worker died on it twice
    (the second time on its own); a job run again after its worker died is ``again(job)``. On an
    interrupt the flag is set, the tasks cancelled, ``cleanup(job)`` called for every job not done,
    and the interrupt raised again."""
    run = _Run(client, fn, jobs, done, lost, again)
    try:
        run.until_done()
    except BaseException:
        run.call_off(cleanup)
        raise
    finally:
        client.unsubscribe_topic(run.name)


class _Run:
    """One batch on a cluster: its tasks, the records that came back, the files run again."""

    def __init__(self, client: Any, fn: Callable, jobs: Sequence[Any], done: Callable, lost: Callable, again: Callable):
        from distributed import Event

        self.client, self.fn, self.jobs, self.done, self.lost, self.again = client, fn, jobs, done, lost, again
        self.name = f"tweenkit-{uuid.uuid4().hex}"
        self.event = Event(self.name, client=client)
        self.arrived: queue.SimpleQueue = queue.SimpleQueue()  # filled on the client's event loop, read here
        client.subscribe_topic(self.name, lambda e: self.arrived.put(e[1]))
        self.by_index = {job.index: job for job in jobs}
        self.recorded: set[int] = set()
        self.retried: set[int] = set()
        self.pending: dict[Any, list[Any]] = {}
        self.submitted = itertools.count()  # every task its own key: a retry under an old key would be the old, failed task

    def submit(self, group: list[Any]) -> None:
        key = f"{self.name}-{next(self.submitted)}-{group[0].index}"
        self.pending[self.client.submit(_run_chunk, self.fn, self.name, group, key=key, pure=False)] = group

    def until_done(self) -> None:
        from distributed import wait

        size = chunk_size(len(self.jobs), sum(self.client.nthreads().values()))
        for i in range(0, len(self.jobs), size):
            self.submit(list(self.jobs[i : i + size]))
        while self.pending:
            try:
                finished, _ = wait(list(self.pending), timeout=PROGRESS_S, return_when="FIRST_COMPLETED")
            except TimeoutError:  # none finished yet: collect what files did
                finished = set()
            self.collect()
            for future in finished:
                self.settle(future, self.pending.pop(future))
                future.release()

    def collect(self) -> None:
        while not self.arrived.empty():
            index, ok, value = self.arrived.get()
            if index not in self.recorded:  # a file Dask ran again (its worker died later in the task) is taken once
                self.recorded.add(index)
                job = self.by_index[index]
                self.done(job, pickle.loads(value)) if ok else self.lost(job, value)

    def settle(self, future: Any, group: list[Any]) -> None:
        from distributed.scheduler import KilledWorker

        left = [j for j in group if j.index not in self.recorded]
        if not left:
            return
        e = future.exception() if future.status == "error" else None
        if not isinstance(e, KilledWorker):
            for job in left:
                self.recorded.add(job.index)
                self.lost(job, f"{type(e).__name__}: {e}" if e else "its result never came back")
            return
        # The worker died on the first file without a result (or just after it, before its result went
        # out): that one runs again on its own, the rest again as a group; ``again`` marks them as such.
        first, rest = left[0], left[1:]
        if first.index in self.retried:
            self.recorded.add(first.index)
            self.lost(first, DIED)
        else:
            self.retried.add(first.index)
            self.submit([self.again(first)])
        if rest:
            self.submit([self.again(j) for j in rest])

    def call_off(self, cleanup: Callable[[Any], None]) -> None:
        """Set the flag, let the files under way stop, cancel the rest, clean up after every file not done."""
        from distributed import wait

        self.event.set()
        try:
            wait(list(self.pending), timeout=CANCEL_WAIT_S)
        except Exception:  # a timeout or a lost connection: clean up all the same
            pass
        self.client.cancel(list(self.pending))
        for job in (j for j in self.jobs if j.index not in self.recorded):
            cleanup(job)
        self.event.clear()  # the scheduler forgets the flag
