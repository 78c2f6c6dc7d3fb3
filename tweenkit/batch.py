"""Many files in one run: what ``complete``, ``convert``, ``retarget`` and ``check`` do with folders and globs.

Inputs are files, folders (searched recursively for every format tweenkit reads) and glob
patterns; the outputs mirror the input tree under one output folder. Files are processed by
a pool of worker processes, each loading the model once; a file's failure (a bad file, a
broken quality gate, even a worker killed by a crash in a native library) fails that file
only. Every file gets a :class:`Record`; the run ends with a :class:`BatchResult`, which writes
the summary JSON and JUnit XML that CI systems read.

    from tweenkit import batch
    jobs = batch.plan("complete", batch.find_inputs(["mocap/"]), "done/", to="glb")
    result = batch.run("complete", jobs, options={"options": CompletionOptions(KeySpec(every=10), "slerp")})
    print(result.summary_line())
"""

from __future__ import annotations

import dataclasses
import functools
import glob
import hashlib
import json
import multiprocessing
import operator
import os
import re
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tweenkit import cancel, cluster, formats
from tweenkit.atomic import write_json, write_text
from tweenkit.errors import TweenkitError, UsageError
from tweenkit.report.records import FIGURES, figure


@dataclass(frozen=True)
class Task:
    """What a batch does to each file: its name, whether it writes an output, the summary's verb."""

    name: str
    writes: bool
    verb: str

    def run(self, job: Job, options: dict) -> tuple[dict, str | None]:
        """The file's JSON report, and a problem that fails it (None when it passes)."""
        from tweenkit import checks, pipeline

        if not self.writes:
            report = checks.check_file(job.input, options.get("read_options"))
            failing = report["problems"] + (report["warnings"] if options.get("strict") else [])
            return report, "; ".join(failing) or None
        run = {"complete": pipeline.complete, "convert": pipeline.convert, "retarget": pipeline.retarget_file}[self.name]
        return run(job.input, job.output, **options).to_json(), None


TASKS = {
    t.name: t
    for t in (
        Task("complete", True, "completed"),
        Task("convert", True, "completed"),
        Task("retarget", True, "completed"),
        Task("check", False, "checked"),
    )
}
CLOCK_SLACK_S = 5.0  # a shared filesystem's clock may run this far behind this machine's
MANIFEST = ".tweenkit-batch.json"  # in the output folder: what --skip-existing compares with
_MAGIC = re.compile(r"[*?\[]")


# --- inputs and outputs ----------------------------------------------------------------------


def is_pattern(path: str | Path) -> bool:
    """Whether an input is a glob pattern (``*``, ``?``, ``[...]``) rather than a path."""
    return bool(_MAGIC.search(str(path)))


def find_inputs(patterns: list[str | Path]) -> list[tuple[Path, Path]]:
    """(file, path relative to where it was found) for every readable file the patterns name:
    files as given, folders searched recursively, glob patterns expanded (``**`` included).
    Sorted, each file once (two names of one file, through a link, count once); a file keeps the
    name it was given by (a link is not resolved: messages name what the user typed)."""
    found: dict[Path, tuple[Path, Path]] = {}  # the real file -> (the name given, the relative path)

    def add(p: Path, rel: Path) -> None:
        found.setdefault(p.resolve() if p.exists() else p, (p, rel))

    for pattern in map(str, patterns):
        if is_pattern(pattern):
            parts = Path(pattern).parts
            base = Path(*parts[: next(i for i, part in enumerate(parts) if is_pattern(part))] or ["."])
            matches = [Path(m) for m in sorted(glob.glob(pattern, recursive=True)) if Path(m).is_file()]
            if not matches:
                raise UsageError(f"no file matches {pattern!r}")
            for m in matches:
                add(m, m.relative_to(base) if m.is_relative_to(base) else Path(m.name))
        elif Path(pattern).is_dir():
            root = Path(pattern)
            files = sorted(
                p
                for p in root.rglob("*")
                if p.is_file()
                and formats.extension(p) in formats.READERS
                and not any(part.startswith(".") for part in p.relative_to(root).parts)
            )
            for p in files:
                add(p, p.relative_to(root))
        else:
            add(Path(pattern), Path(Path(pattern).name))
    return sorted(found.values(), key=lambda kv: str(kv[1]))


def shard(inputs: list[tuple[Path, Path]], spec: str | None) -> list[tuple[Path, Path]]:
    """The inputs of shard ``I/N`` (1-based): each file belongs to one shard, chosen by a hash of its
    relative path, so the same file lands in the same shard on every machine and in every run."""
    if not spec:
        return inputs
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", spec)
    if not m or not 1 <= int(m[1]) <= int(m[2]):
        raise UsageError(f"--shard takes I/N with 1 <= I <= N, not {spec!r}")
    i, n = int(m[1]), int(m[2])
    return [(p, rel) for p, rel in inputs if int(hashlib.sha1(str(rel).encode()).hexdigest(), 16) % n == i - 1]


@dataclass
class Job:
    index: int
    input: Path
    output: Path | None  # None for check
    rel: str
    # On a cluster, a file run again after its worker died: an output newer than this (the run's
    # start, seconds since the epoch) was written by this run before the death, and is overwritten.
    rerun_after: float | None = None


def plan(task: str, inputs: list[tuple[Path, Path]], out_dir: str | Path | None, to: str | None = None) -> list[Job]:
    """One job per input; outputs under ``out_dir`` mirror the inputs' relative paths, in format ``to``
    (default: each input's own extension)."""
    if task not in TASKS:
        raise UsageError(f"unknown task {task!r}")
    if TASKS[task].writes and out_dir is None:
        raise UsageError("several inputs need -o/--output to name a folder")
    if to is not None and to.lower().lstrip(".") not in formats.WRITERS:
        raise UsageError(f"--to {to!r} is not a format tweenkit writes ({', '.join(sorted(formats.WRITERS))})")
    jobs, seen = [], {}
    for k, (path, rel) in enumerate(inputs):
        out = None
        if TASKS[task].writes:
            ext = to.lower().lstrip(".") if to else formats.extension(path)
            out = Path(out_dir) / rel.with_suffix("." + ext)
            if out.resolve() == path.resolve():
                raise UsageError("output would overwrite the input", out)
            if out in seen:
                raise UsageError(f"{seen[out]} and {path} would both write {out}")
            seen[out] = path
        jobs.append(Job(k, path, out, str(rel)))
    return jobs


# --- quality gates -----------------------------------------------------------------------------

_OPS = {">=": operator.ge, "<=": operator.le, "==": operator.eq, "!=": operator.ne, ">": operator.gt, "<": operator.lt}
_GATE = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(>=|<=|==|!=|>|<)\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf)\s*$")


@dataclass(frozen=True)
class Gate:
    """``--fail-on "foot_sliding>2.0"``: a file whose report has ``figure op value`` fails."""

    figure: str
    op: str
    value: float

    @classmethod
    def parse(cls, text: str) -> Gate:
        m = _GATE.match(text)
        if not m:
            raise UsageError(f"--fail-on {text!r}: expected FIGURE OP NUMBER, e.g. 'foot_sliding>2.0' (OP: {' '.join(_OPS)})")
        if m[1] not in FIGURES:
            raise UsageError(f"--fail-on {text!r}: no report figure is called {m[1]!r} (figures: {', '.join(FIGURES)})")
        return cls(m[1], m[2], float(m[3]))

    def broken(self, report: dict) -> str | None:
        """A message when any clip of a completion's JSON ``report`` breaks the gate, else None (a
        figure a report lacks passes)."""
        clips = report.get("clips", [])
        for clip in clips:
            value = figure(clip, self.figure)
            if value is not None and _OPS[self.op](value, self.value):
                name = f" ({clip['name']})" if clip.get("name") and len(clips) > 1 else ""
                return f"quality gate {self.figure}{self.op}{self.value:g} broken{name}: {self.figure} = {value:.4g}"
        return None


# --- one file ------------------------------------------------------------------------------------


@dataclass
class Record:
    """What happened to one file."""

    input: str
    output: str | None
    status: str  # completed, failed, skipped
    error: str | None = None
    seconds: float = 0.0
    report: dict = field(default_factory=dict)

    @classmethod
    def of(cls, job: Job, status: str, error: str | None = None, seconds: float = 0.0, report: dict | None = None) -> Record:
        return cls(str(job.input), str(job.output) if job.output else None, status, error, seconds, report or {})


def _process(task: str, job: Job, options: dict, gates: list[Gate]) -> Record:
    start = time.perf_counter()
    try:
        report, problem = TASKS[task].run(job, options)
        problem = problem or next((m for m in (g.broken(report) for g in gates) if m), None)
        error = f"{job.input}: {problem}" if problem else None
        status = "failed" if error else "completed"
    except TweenkitError as e:
        report, status, error = {}, "failed", str(e)
    return Record.of(job, status, error, round(time.perf_counter() - start, 4), report)


def _remote(task: str, options: dict, gates: list[Gate], job: Job, flag_name: str) -> Record:
    """One file on a Dask worker (:mod:`tweenkit.cluster`): stopped at its next stage once the run is called off."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one thread per task: the worker runs as many as it has threads
    if job.rerun_after is not None and job.output is not None and job.output.exists():
        if job.output.stat().st_mtime >= job.rerun_after:
            options = {**options, "force": True}
    with cancel.watching(cluster.Flag(flag_name)):
        cancel.check()  # a file not started when the run was called off is not started
        return _process(task, job, options, gates)


def _worker(task: str, options: dict, gates: list[Gate], conn) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one process per core: no thread pools fighting over them
    while (job := conn.recv()) is not None:
        conn.send((job.index, _process(task, job, options, gates)))


# --- the run -----------------------------------------------------------------------------------


def _fingerprint(task: str, options: dict, path: Path) -> dict:
    """What makes an output up to date: its input's size and time, and the options (but --force)."""
    st = path.stat()
    opts = hashlib.sha1(
        json.dumps([task, {k: repr(v) for k, v in sorted(options.items()) if k != "force"}]).encode()
    ).hexdigest()[:16]
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns, "options": opts}


def _manifest(out_dir: Path) -> dict:
    try:
        return json.loads((out_dir / MANIFEST).read_text())
    except (OSError, ValueError):
        return {}


@dataclass
class BatchResult:
    task: str
    records: list[Record]
    seconds: float

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.records)

    @property
    def failed(self) -> int:
        return self.count("failed")

    def summary_line(self) -> str:
        verb = TASKS[self.task].verb
        return f"{self.count('completed'):,} {verb}, {self.failed:,} failed, {self.count('skipped'):,} skipped in {self.seconds:.0f} s"

    def to_json(self) -> dict:
        return {
            "task": self.task,
            "seconds": round(self.seconds, 3),
            "completed": self.count("completed"),
            "failed": self.failed,
            "skipped": self.count("skipped"),
            "files": [asdict(r) for r in self.records],
        }

    def write_summary(self, path: str | Path) -> None:
        write_json(self.to_json(), path)

    def write_junit(self, path: str | Path) -> None:
        """One test case per file (failures with their message), as GitLab, Jenkins and GitHub Actions read it."""
        from xml.etree import ElementTree as ET

        suite = ET.Element(
            "testsuite",
            name=f"tweenkit {self.task}",
            tests=str(len(self.records)),
            failures=str(self.failed),
            skipped=str(self.count("skipped")),
            time=f"{self.seconds:.3f}",
        )
        for r in self.records:
            case = ET.SubElement(suite, "testcase", classname=f"tweenkit.{self.task}", name=r.input, time=f"{r.seconds:.3f}")
            if r.status == "failed":
                ET.SubElement(case, "failure", message=r.error or "failed").text = r.error
            elif r.status == "skipped":
                ET.SubElement(case, "skipped", message="up to date")
        write_text(ET.tostring(ET.ElementTree(suite).getroot(), encoding="unicode", xml_declaration=True) + "\n", path)


def run(
    task: str,
    jobs: list[Job],
    *,
    options: dict | None = None,
    gates: list[Gate] = (),
    workers: int | None = None,
    skip_existing: bool = False,
    out_dir: str | Path | None = None,
    progress: Callable[[Record, int, int], None] | None = None,
    client: Any = None,
) -> BatchResult:
    """Process ``jobs`` with ``workers`` processes (default: the CPU count), or on the Dask cluster of
    ``client`` (a ``distributed.Client``; :mod:`tweenkit.cluster`). ``options`` are the keyword
    arguments of the task's pipeline function (``options=`` a CompletionOptions, ``force=`` ...). ``progress`` is
    called after each file with its record, the files done and the total. Ctrl-C stops the workers,
    removes what they had half written and raises KeyboardInterrupt."""
    options = dict(options or {})
    if workers is not None and workers < 1:
        raise UsageError("--jobs must be at least 1")
    start = time.perf_counter()
    records: dict[int, Record] = {}
    manifest = _manifest(Path(out_dir)) if out_dir and TASKS[task].writes else {}
    todo = []
    for job in jobs:
        key = str(Path(job.output).relative_to(out_dir)) if job.output and out_dir else None
        if (
            skip_existing
            and key
            and job.output.exists()
            and job.input.exists()
            and manifest.get(key) == _fingerprint(task, options, job.input)
        ):
            records[job.index] = Record.of(job, "skipped")
        else:
            todo.append(job)
    if skip_existing:
        options["force"] = True  # what is not up to date is done again
    done = len(records)

    def finish(index: int, record: Record) -> None:
        nonlocal done
        records[index] = record
        done += 1
        if progress:
            progress(record, done, len(jobs))

    try:
        if client is not None:
            _on_cluster(client, task, todo, options, list(gates), finish)
        else:
            _pool(task, todo, options, list(gates), workers or os.cpu_count() or 1, finish)
    finally:
        if out_dir and TASKS[task].writes:
            _update_manifest(Path(out_dir), task, options, [j for j in jobs if j.index in records], records)
    return BatchResult(task, [records[j.index] for j in jobs], time.perf_counter() - start)


def _update_manifest(out_dir: Path, task: str, options: dict, jobs: list[Job], records: dict[int, Record]) -> None:
    manifest = _manifest(out_dir)
    for job in jobs:
        key = str(job.output.relative_to(out_dir))
        if records[job.index].status == "completed" and job.input.exists():
            manifest[key] = _fingerprint(task, options, job.input)
        elif records[job.index].status == "failed":
            manifest.pop(key, None)
    if manifest and out_dir.exists():
        write_json(manifest, out_dir / MANIFEST)


def _pool(
    task: str, jobs: list[Job], options: dict, gates: list[Gate], workers: int, finish: Callable[[int, Record], None]
) -> None:
    """Run ``jobs`` on ``workers`` processes, each fed one job at a time over a pipe of its own, so a
    worker that dies (a crash in native code, the OOM killer) fails only the file it had and leaves
    the others' channels intact; a replacement takes its place."""
    if not jobs:
        return
    from multiprocessing.connection import wait

    # fork starts workers at once; a process that already runs torch's thread pools is not safe to fork.
    forkable = "fork" in multiprocessing.get_all_start_methods() and "torch" not in sys.modules
    ctx = multiprocessing.get_context("fork" if forkable else "spawn")
    waiting = list(reversed(jobs))
    slots: dict[int, list] = {}  # worker id -> [process, its end of the pipe, its job or None]

    def start(wid: int) -> None:
        ours, theirs = ctx.Pipe()
        proc = ctx.Process(target=_worker, args=(task, options, gates, theirs), daemon=True)
        proc.start()
        theirs.close()
        slots[wid] = [proc, ours, None]

    def feed(wid: int) -> None:
        job = waiting.pop() if waiting else None
        slots[wid][1].send(job)
        slots[wid][2] = job

    for wid in range(min(workers, len(jobs))):
        start(wid)
        feed(wid)
    try:
        while busy := {wid: s for wid, s in slots.items() if s[2] is not None}:
            ready = set(wait([s[1] for s in busy.values()] + [s[0].sentinel for s in busy.values()], timeout=1.0))
            for wid, (proc, conn, job) in busy.items():
                record = None
                if conn in ready:
                    try:
                        _, record = conn.recv()
                    except (EOFError, OSError):  # it died while answering
                        record = None
                if record is None and (conn in ready or proc.sentinel in ready) and not proc.is_alive():
                    record = Record.of(job, "failed", f"{job.input}: {cluster.DIED} (exit code {proc.exitcode})")
                    conn.close()
                    start(wid)
                if record is not None:
                    finish(job.index, record)
                    feed(wid)
    except BaseException:
        for proc, _, _ in slots.values():
            proc.terminate()
        for proc, _, job in slots.values():
            proc.join(5)
            if job is not None and job.output is not None:
                _remove_partial(job.output)
        raise
    for proc, _, _ in slots.values():
        proc.join(5)


def _on_cluster(
    client: Any, task: str, jobs: list[Job], options: dict, gates: list[Gate], finish: Callable[[int, Record], None]
) -> None:
    """Run ``jobs`` on a Dask cluster. Workers get absolute paths (theirs is another working folder);
    records and messages name the files as the user did."""
    if not jobs:
        return
    cluster.check_visible(client, jobs[0].input.absolute())
    absolute = [Job(j.index, j.input.absolute(), j.output.absolute() if j.output else None, j.rel) for j in jobs]
    spelled = {j.index: j for j in jobs}

    def as_given(job: Job, record: Record) -> Record:
        given = spelled[job.index]
        error, report = record.error, dict(record.report)
        for key, path, own in (("input", job.input, given.input), ("output", job.output, given.output)):
            if path is not None:
                error = error.replace(str(path), str(own)) if error else error
                if report.get(key) == str(path):  # the report names the files as --jobs would
                    report[key] = str(own)
        return Record.of(given, record.status, error, record.seconds, report)

    def lost(job: Job, why: str) -> None:
        finish(job.index, as_given(job, Record.of(job, "failed", f"{job.input}: {why}")))

    def cleanup(job: Job) -> None:
        if job.output is not None:
            _remove_partial(job.output)

    started = time.time() - CLOCK_SLACK_S

    def again(job: Job) -> Job:
        return dataclasses.replace(job, rerun_after=started)

    fn = functools.partial(_remote, task, options, gates)
    cluster.run_on(client, fn, absolute, lambda job, record: finish(job.index, as_given(job, record)), lost, cleanup, again)


def _remove_partial(output: Path) -> None:
    """What a killed worker may have left beside ``output``: its temporary files and folders."""
    import shutil

    for leftover in output.parent.glob(f".{glob.escape(output.name)}.*"):
        shutil.rmtree(leftover, ignore_errors=True) if leftover.is_dir() else leftover.unlink(missing_ok=True)
    for beside in formats.companions(output):
        for leftover in beside.parent.glob(f".{glob.escape(beside.name)}.*"):
            leftover.unlink(missing_ok=True)


# --- the command line's batch runs ----------------------------------------------------------------


@dataclass(frozen=True)
class BatchSettings:
    """How many files are run: output format, local processes or a Dask scheduler, the summary and
    JUnit files, a shard, and whether up-to-date outputs are skipped."""

    to: str | None = None
    jobs: int | None = None
    scheduler: str | None = None
    summary: Path | None = None
    junit: Path | None = None
    shard: str | None = None
    skip_existing: bool = False

    def given(self) -> bool:
        return any(v not in (None, False) for v in asdict(self).values())


def is_single(inputs: list[Path], output: Path | None, settings: BatchSettings) -> bool:
    """One input file to one output file, with no batch setting: the plain path (no pool, the full report)."""
    plain = len(inputs) == 1 and not inputs[0].is_dir() and not is_pattern(inputs[0])
    return plain and (output is None or not output.is_dir()) and not settings.given()


def _jobs_for(
    task: str, inputs: list[Path], output: Path | None, shard_spec: str | None, to: str | None
) -> tuple[list[Job], Path | None]:
    """The jobs of a command's inputs, and the output folder (a single file named by -o is that file)."""
    found = shard(find_inputs(inputs), shard_spec)
    if not TASKS[task].writes:
        return plan(task, found, None), None
    if (
        len(found) == 1
        and output is not None
        and not output.is_dir()
        and not str(output).endswith(os.sep)
        and not inputs[0].is_dir()
    ):
        return [Job(0, found[0][0], output, str(found[0][1]))], output.parent
    return plan(task, found, output, to), output


def run_files(
    task: str,
    inputs: list[Path],
    output: Path | None,
    settings: BatchSettings,
    options: dict,
    gates: list[str] = (),
    json_out: bool = False,
) -> None:
    """A command over many files: progress on stderr, a summary line, --summary/--junit; raises
    ``typer.Exit(1)`` when any file failed."""
    import typer

    from tweenkit.console import error, on_terminal, progress, say, warning

    if not TASKS[task].writes and (settings.to or settings.skip_existing):
        raise UsageError("check writes nothing: --to and --skip-existing do not apply")
    if settings.scheduler and settings.jobs:
        raise UsageError("--jobs is for worker processes on this machine; with --scheduler the cluster's workers do the files")
    parsed_gates = [Gate.parse(g) for g in gates]
    jobs, out_dir = _jobs_for(task, inputs, output, settings.shard, settings.to)
    tty = on_terminal()
    with progress() as update:

        def shown(record: Record, done: int, total: int) -> None:
            if record.status != "failed":  # a failed file's error line says what failed it
                for w in record.report.get("warnings", []) + record.report.get("source", {}).get("warnings", []):
                    warning(f"{record.input}: {w}")
            if record.status == "failed":
                error(record.error)
            elif not tty:
                say(
                    f"{'ok' if record.status == 'completed' else record.status}: {record.input}"
                    + (f" -> {record.output}" if record.output else "")
                )
            if tty:
                update("files", done, total)

        with cluster.connected(settings.scheduler) as client:
            result = run(
                task,
                jobs,
                options=options,
                gates=parsed_gates,
                workers=settings.jobs,
                skip_existing=settings.skip_existing,
                out_dir=out_dir,
                progress=shown,
                client=client,
            )
    if settings.summary:
        result.write_summary(settings.summary)
    if settings.junit:
        result.write_junit(settings.junit)
    if json_out:
        print(json.dumps(result.to_json(), indent=2))
    say(result.summary_line())
    if result.failed:
        raise typer.Exit(1)
