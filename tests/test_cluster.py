"""Batch runs on a Dask cluster (``--scheduler``): a LocalCluster and a scheduler with workers started apart."""

import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest
from helpers import interrupt_a_batch

from tweenkit import batch

distributed = pytest.importorskip("distributed")

BIN = Path(sys.executable).parent
TWEENKIT = BIN / "tweenkit"
RUN = ["complete", "--every", "10", "--method", "twtr"]


def tweenkit(*args, timeout: int = 300, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([TWEENKIT, *map(str, args)], capture_output=True, text=True, timeout=timeout, cwd=cwd)


def batch_run(library: Path, out: Path, *how: str) -> subprocess.CompletedProcess:
    """The library completed into ``out`` (summary and JUnit beside it), run ``how``."""
    return tweenkit(RUN[0], library, "-o", out, *RUN[1:], "--summary", f"{out}.json", "--junit", f"{out}.xml", *how)


def files_of(folder: Path) -> dict[str, object]:
    """Every file's bytes; a USDZ's members' (USD's zip writer stamps each member with the time it wrote it)."""

    def content(p: Path) -> object:
        if p.suffix != ".usdz":
            return p.read_bytes()
        with zipfile.ZipFile(p) as z:
            return [(i.filename, z.read(i)) for i in z.infolist()]

    return {str(p.relative_to(folder)): content(p) for p in sorted(folder.rglob("*")) if p.is_file()}


def summary_of(out: Path) -> list[tuple]:
    """The summary's records, the output folder's name and the times left out."""

    def figures(node):
        if isinstance(node, list):
            return [figures(v) for v in node]
        return {k: figures(v) for k, v in node.items() if k != "seconds"} if isinstance(node, dict) else node

    text = Path(f"{out}.json").read_text().replace(str(out), "OUT")
    return [(r["input"], r["output"], r["status"], r["error"], figures(r["report"])) for r in json.loads(text)["files"]]


def junit_of(out: Path) -> list[tuple]:
    suite = ElementTree.parse(f"{out}.xml").getroot()
    return [(c.get("name"), [(f.tag, f.get("message")) for f in c]) for c in suite]


@pytest.fixture(scope="module")
def reference(library_module, tmp_path_factory):
    """What ``--jobs 2`` makes of the library: the run and its output folder."""
    out = tmp_path_factory.mktemp("jobs2") / "out"
    return batch_run(library_module, out, "--jobs", "2"), out


@pytest.fixture(scope="module")
def library_module(bandai_clips, tmp_path_factory):
    """The batch tests' library (real clips in a tree, a USDZ figure, three broken files), once for the module."""
    from conftest import make_library

    return make_library(bandai_clips, tmp_path_factory.mktemp("lib"))


def start_scheduler(
    folder: Path, workers: int, wrap: list[str] = (), env: dict[str, str] | None = None
) -> tuple[str, list[subprocess.Popen]]:
    """A ``dask scheduler`` and ``workers`` one-thread ``dask worker`` processes on 127.0.0.1 (each run
    through ``wrap``, with ``env`` added to the environment), as a user starts them by hand.
    Returns the address and the processes."""
    file = folder / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": {**os.environ, **(env or {})}}
    procs = [
        subprocess.Popen(
            [BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", file], **quiet
        )
    ]
    deadline = time.time() + 60
    while not file.exists() and time.time() < deadline:
        time.sleep(0.2)
    for i in range(workers):
        procs.append(
            subprocess.Popen(
                [*wrap, BIN / "dask", "worker", "--scheduler-file", file, "--nthreads", "1", "--no-dashboard", "--name", f"w{i}"],
                **quiet,
            )
        )
    address = json.loads(file.read_text())["address"]
    with distributed.Client(address, timeout=30) as client:
        client.wait_for_workers(workers, timeout=60)
    return address, procs


def stop(procs: list[subprocess.Popen]) -> None:
    for p in reversed(procs):
        p.terminate()
    for p in procs:
        p.wait(30)


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    address, procs = start_scheduler(tmp_path_factory.mktemp("dask"), 2)
    yield address
    stop(procs)


def assert_same_run(run: subprocess.CompletedProcess, out: Path, reference) -> None:
    ref_run, ref_out = reference
    assert run.returncode == ref_run.returncode == 1, run.stderr[-2000:]  # the three broken files fail, as with --jobs
    assert (
        run.stderr.splitlines()[-1].split(" in ")[0]
        == ref_run.stderr.splitlines()[-1].split(" in ")[0]
        == "5 completed, 3 failed, 0 skipped"
    )
    assert files_of(out) == files_of(ref_out)  # byte for byte, the --skip-existing manifest included
    assert summary_of(out) == summary_of(ref_out)
    assert junit_of(out) == junit_of(ref_out)


def test_a_local_cluster_gives_what_jobs_2_gives(library_module, reference, tmp_path):
    out = tmp_path / "out"
    assert_same_run(batch_run(library_module, out, "--scheduler", "local:2"), out, reference)
    again = batch_run(library_module, out, "--scheduler", "local:2", "--skip-existing")
    assert "0 completed, 3 failed, 5 skipped" in again.stderr  # the manifest is the one --jobs writes and reads


def test_a_scheduler_and_workers_started_apart_give_what_jobs_2_gives(library_module, reference, scheduler, tmp_path):
    out = tmp_path / "out"
    assert_same_run(batch_run(library_module, out, "--scheduler", scheduler), out, reference)
    with distributed.Client(scheduler) as client:
        loads = client.run(lambda: __import__("tweenkit.methods", fromlist=["_load_twtr"])._load_twtr.cache_info().misses)
    assert sorted(loads.values()) == [1, 1], loads  # the model once per worker process, for five files


def test_relative_paths_are_named_as_given_in_the_summary(library_module, tmp_path):
    """Workers get absolute paths; the records, messages and reports name the files as the user did."""
    shutil.copytree(library_module, tmp_path / "lib")
    runs = {}
    for how in (["--jobs", "2"], ["--scheduler", "local:2"]):
        out = f"out_{how[0][2:]}"
        run = tweenkit("convert", "lib", "-o", out, "--to", "bvh", "--summary", f"{out}.json", *how, cwd=tmp_path)
        assert run.returncode == 1, run.stderr[-2000:]  # the three broken files
        text = (tmp_path / f"{out}.json").read_text().replace(out, "OUT")
        runs[how[0]] = [(r["input"], r["output"], r["status"], r["error"], r["report"]) for r in json.loads(text)["files"]]
    assert runs["--jobs"] == runs["--scheduler"]
    assert all(not r[1].startswith("/") for r in runs["--scheduler"] if r[1])


def test_jobs_and_scheduler_together_are_refused(library_module, tmp_path):
    run = batch_run(library_module, tmp_path / "out", "--scheduler", "local:2", "--jobs", "2")
    assert (
        run.returncode == 2 and run.stderr.startswith("error: --jobs is for worker processes") and not (tmp_path / "out").exists()
    )
    bad = batch_run(library_module, tmp_path / "out", "--scheduler", "nonsense")
    assert bad.returncode == 2 and "--scheduler takes a Dask scheduler's address" in bad.stderr


class CrashOn(distributed.WorkerPlugin):
    """Makes every worker (restarted ones too) die as a segfault would, on one file; with ``once``
    (a marker file's path), only the first time."""

    def __init__(self, name: str, once: str | None = None, after: bool = False):
        self.name, self.once, self.after = name, once, after

    def setup(self, worker) -> None:
        from tweenkit import batch as b

        real, name, once, after = b._process, self.name, self.once, self.after

        def crashing(task, job, options, gates):
            if job.input.name == name and not (once and Path(once).exists()):
                if after:  # the file written, its record not yet sent
                    real(task, job, options, gates)
                if once:
                    Path(once).touch()
                os._exit(11)
            return real(task, job, options, gates)

        b._process = crashing


def test_workers_keep_glibcs_own_memory_settings(tmp_path):
    """A nanny starts its worker with MALLOC_TRIM_THRESHOLD_=65536 (every array of 128 kB or more
    then mapped afresh: a run 8-10% slower); a local cluster's workers, and workers
    started by hand with ``tuning_environment()``, have it unset, and still one thread for BLAS."""
    from tweenkit import cluster

    def environment():
        return {k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}

    want = {"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    with cluster.local_cluster(1) as local, distributed.Client(local) as client:
        assert list(client.run(environment).values()) == [want]
    address, procs = start_scheduler(tmp_path, 1, env=cluster.tuning_environment())
    try:
        with distributed.Client(address, timeout=30) as client:
            assert list(client.run(environment).values()) == [want]
    finally:
        stop(procs)


def test_a_worker_that_dies_fails_only_its_file(library_module, tmp_path):
    import cloudpickle

    from tweenkit import cluster

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    jobs = batch.plan("convert", batch.find_inputs([library_module]), tmp_path / "out", to="bvh")
    with cluster.local_cluster(2) as local, distributed.Client(local) as client:
        client.register_plugin(CrashOn("figure.usdz"))
        result = batch.run("convert", jobs, out_dir=tmp_path / "out", client=client)
        client.wait_for_workers(2, timeout=60)  # the killed workers were replaced
    status = {Path(r.input).name: (r.status, r.error) for r in result.records}
    assert status["figure.usdz"] == ("failed", f"{library_module.resolve() / 'figure.usdz'}: {cluster.DIED}")
    assert sum(s == "completed" for s, _ in status.values()) == 4, status  # the 4 BVH clips; the 3 broken fail on their own
    assert not any(p.name.startswith(".figure") for p in (tmp_path / "out").iterdir())


@pytest.mark.parametrize("after", [False, True], ids=["while-working", "after-writing-its-output"])
def test_a_file_whose_worker_died_once_is_run_again_and_completes(library_module, tmp_path, after):
    import cloudpickle

    from tweenkit import cluster

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    jobs = batch.plan("convert", batch.find_inputs([library_module]), tmp_path / "out", to="bvh")
    with cluster.local_cluster(2) as local, distributed.Client(local) as client:
        client.register_plugin(CrashOn("dataset-2_raise-up-both-hands_active_010.bvh", once=str(tmp_path / "died"), after=after))
        result = batch.run("convert", jobs, out_dir=tmp_path / "out", client=client)
    assert (tmp_path / "died").exists()  # its worker did die on it
    status = {Path(r.input).name: r.status for r in result.records}
    assert status["dataset-2_raise-up-both-hands_active_010.bvh"] == "completed"
    assert sum(s == "completed" for s in status.values()) == 5  # 4 BVH clips and the figure; the 3 broken fail on their own


def _can_hide_folders() -> bool:
    return shutil.which("unshare") is not None and subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _can_hide_folders(), reason="needs unshare -m (root) to give the workers another view of the filesystem")
def test_a_path_the_workers_cannot_see_is_said_before_the_run(library_module, tmp_path):
    hidden = tmp_path / "hidden"
    shutil.copytree(library_module, hidden)
    # The workers' own mount namespace puts an empty folder over the inputs: this machine sees them, they do not.
    wrap = ["unshare", "-m", "sh", "-c", f'mount -t tmpfs none "{hidden}" && exec "$0" "$@"']
    address, procs = start_scheduler(tmp_path, 1, wrap)
    try:
        run = batch_run(hidden, tmp_path / "out", "--scheduler", address)
    finally:
        stop(procs)
    first = batch.find_inputs([hidden])[0][0]
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        f"error: the Dask workers cannot see {first}: give paths on a filesystem they share with this machine"
    ]
    assert not (tmp_path / "out").exists() and not Path(f"{tmp_path / 'out'}.json").exists()


@pytest.mark.slow
def test_ctrl_c_cancels_the_cluster_run_and_leaves_no_partial_output(library_module, tmp_path):
    interrupt_a_batch(library_module, tmp_path, "--scheduler", "local:2")
