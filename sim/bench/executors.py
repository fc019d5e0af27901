"""Where bench runs execute: a local process pool (default) or Ray (a local or an existing cluster).

A :class:`BenchJob` is one bench run: the resolved scenario (seed and duration applied), its run folder, the
peers and the SLAM overrides. Every executor calls :func:`run_job` in a worker with one thread per run
(``OMP_NUM_THREADS`` etc. = 1), so a run's numbers do not depend on where it ran, and yields a
:class:`JobResult` per job as each finishes (completion order).

- :class:`ProcessExecutor`: ``jobs`` spawned processes on this machine.
- :class:`RayExecutor`: one Ray task per job with ``num_cpus=1``; a task whose worker process died (killed,
  out of memory, node lost) is re-run up to ``max_retries`` times; an exception inside a run is not retried (it
  is deterministic) but reported as that run's error. ``address=None`` starts a local Ray instance with
  ``jobs`` CPUs; ``"auto"`` or ``"HOST:PORT"`` joins an existing cluster (every worker node needs legosm
  installed with the ``cluster`` extra, same version). The sequence is simulated on the worker that runs the
  job: only the job (the scenario model, a few kB) goes out and the metrics (a few kB) come back through the
  object store. Without a shared results folder the run folders stay on the workers' disks and the driver
  writes each result's ``metrics.json`` and ``job.json`` into its own folder (:func:`record_result`).

A finished run folder holds ``job.json`` (:data:`JOB_FORMAT`) with the job's key (a hash of the scenario, seed,
peers and overrides): :func:`finished_metrics` reads back the metrics of a run that need not be computed again.
"""
from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from legosm.errors import LegosmError

__all__ = ["BenchJob", "JobResult", "run_job", "finished_metrics", "record_result", "ProcessExecutor",
           "RayExecutor", "make_executor", "run_with_progress", "one_thread_env", "ENGINES", "JOB_FORMAT", "THREAD_VARS", "BULKY"]

JOB_FORMAT = "legosm-job/1"
ENGINES = ("process", "ray")
#: What a finished run may drop to save disk (:attr:`BenchJob.prune`): the simulated scans and labels (about
#: 0.7 GB per 100 s) and the map keyframes; the sequence's description, stamps and truth stay, and everything
#: the metrics, reports and figures read.
BULKY = ("sequence/scans", "sequence/labels", "map_keyframes.npz")
#: Thread-count variables set to 1 in every worker: one core per run.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@dataclass(frozen=True, eq=False)
class BenchJob:
    """One bench run: ``scenario`` (a :class:`sim.bench.scenario.Scenario` with its seed), the run folder
    ``out``, ``peers`` and ``slam_overrides`` (nested dict over the scenario's ``slam:``); ``tag`` names the
    job in progress lines and tables (e.g. the sweep configuration)."""

    scenario: object
    out: str
    peers: tuple = ()
    slam_overrides: dict | None = None
    tag: str = ""
    prune: tuple = ()
    """Paths inside the run folder removed once the run finished (e.g. :data:`BULKY`: the simulated scans)."""

    @property
    def label(self) -> str:
        sc = self.scenario
        return f"{self.tag + ' ' if self.tag else ''}{sc.name} seed {sc.seed}"

    def key(self) -> str:
        """A hash of everything that decides the run's result (not its folder)."""
        doc = {"scenario": self.scenario.model_dump(mode="json"), "peers": list(self.peers),
               "slam_overrides": self.slam_overrides or {}}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:20]


@dataclass
class JobResult:
    """What came back from one job: ``metrics`` (the run's ``metrics.json``) or ``error`` (one line);
    ``reused``: read from a finished run folder, not computed; ``recovered``: the run found the temporary
    folder of an earlier attempt whose process died (a retried job)."""

    job: BenchJob
    metrics: dict | None = None
    error: str | None = None
    host: str = ""
    pid: int = 0
    wall_s: float = 0.0
    reused: bool = False
    recovered: int = 0


def _job_doc(job: BenchJob, host: str) -> dict:
    sc = job.scenario
    return {"format": JOB_FORMAT, "key": job.key(), "scenario": sc.name, "seed": sc.seed, "tag": job.tag,
            "peers": list(job.peers), "slam_overrides": job.slam_overrides or {}, "host": host,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def run_job(job: BenchJob) -> JobResult:
    """Run ``job`` here (in a worker): the bench run into ``job.out`` (replacing what is there), then its
    ``job.json``. Never raises for a failed run: the error is in the result."""
    from legosm.io.atomic import atomic_write_text, remove_stale
    from sim.bench.run import run_bench

    host, t0 = socket.gethostname(), time.perf_counter()
    recovered = len(remove_stale(job.out))  # an earlier attempt of this job died mid-run
    try:
        res = run_bench(job.scenario, job.out, progress=False, overwrite=True, peers=job.peers,
                        slam_overrides=job.slam_overrides)
        _prune(Path(job.out), job.prune)
        atomic_write_text(Path(job.out) / "job.json", json.dumps(_job_doc(job, host), indent=1) + "\n")
        return JobResult(job, res.metrics, None, host, os.getpid(), time.perf_counter() - t0, recovered=recovered)
    except Exception as exc:  # a failed run is reported with its cause, the others go on
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        return JobResult(job, None, msg, host, os.getpid(), time.perf_counter() - t0, recovered=recovered)


def _prune(out: Path, rels) -> None:
    import shutil

    for rel in rels:
        p = out / rel
        if p.is_dir():
            shutil.rmtree(p)
        else:
            p.unlink(missing_ok=True)


def finished_metrics(job: BenchJob) -> dict | None:
    """The metrics of ``job`` when its folder already holds the finished run of the same job, else None."""
    out = Path(job.out)
    try:
        doc = json.loads((out / "job.json").read_text())
        if doc.get("format") != JOB_FORMAT or doc.get("key") != job.key():
            return None
        from sim.bench.run import METRICS_FILE

        return json.loads((out / METRICS_FILE).read_text())
    except (OSError, ValueError, AttributeError):
        return None


def record_result(res: JobResult) -> None:
    """On the driver: a result whose run folder is not here (a worker on another machine, no shared folder)
    gets its ``metrics.json`` and ``job.json`` written here, so the run counts as finished on resume."""
    from legosm.io.atomic import atomic_write_text
    from sim.bench.run import METRICS_FILE

    out = Path(res.job.out)
    if res.metrics is None or (out / "job.json").is_file():
        return
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / METRICS_FILE, json.dumps(res.metrics, indent=1) + "\n")
    atomic_write_text(out / "job.json", json.dumps({**_job_doc(res.job, res.host), "remote": True}, indent=1)
                      + "\n")


def run_with_progress(executor, jobs, *, label: str, console, progress: bool, done, header: str | None = None
                      ) -> Iterator[JobResult]:
    """Run ``jobs`` on the entered ``executor`` and yield each result as it finishes, recorded
    (:func:`record_result`): a progress bar with the last run (``done(result)`` says how it ended) and, when the
    console is a log rather than a terminal, one line per finished run; ``header`` printed first."""
    from legosm.progress import ProgressBar

    jobs = list(jobs)
    with ProgressBar(label, len(jobs), enabled=progress, count="{task.completed:.0f}/{task.total:.0f} runs",
                     fields="{task.fields[last]}", console=console, last="") as bar:
        if progress and header:
            console.print(header)
        for k, r in enumerate(executor.run(jobs), 1):
            record_result(r)
            text = f"{r.job.label}: {done(r)}"
            bar.update(advance=1, last=text)
            if progress and not console.is_terminal:
                console.print(f"[{k}/{len(jobs)}] {text} ({r.host}, {r.wall_s:.0f} s)")
            yield r


@contextmanager
def one_thread_env():
    """Thread-count variables set to 1 while worker processes start (they inherit them: one core per run)."""
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    os.environ.update({k: "1" for k in THREAD_VARS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class ProcessExecutor:
    """``jobs`` spawned worker processes on this machine."""

    name = "process"

    def __init__(self, jobs: int = 1):
        self.jobs = max(1, int(jobs))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def describe(self) -> str:
        return f"local process pool, {self.jobs} worker(s)"

    def run(self, jobs: Iterable[BenchJob]) -> Iterator[JobResult]:
        import multiprocessing as mp
        from concurrent.futures.process import BrokenProcessPool

        jobs = list(jobs)
        if not jobs:
            return
        with one_thread_env(), ProcessPoolExecutor(max_workers=min(self.jobs, len(jobs)),
                                                   mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(run_job, j): j for j in jobs}
            for f in as_completed(futures):
                try:
                    yield f.result()
                except BrokenProcessPool as exc:  # a worker died: the pool cannot go on
                    yield JobResult(futures[f], None, f"worker process died ({exc})")


class RayExecutor:
    """One Ray task per job (``num_cpus=1``, ``max_retries`` on a dead worker); see the module doc."""

    name = "ray"

    def __init__(self, jobs: int = 1, address: str | None = None, max_retries: int = 3):
        self.jobs, self.address, self.max_retries = max(1, int(jobs)), address, int(max_retries)
        self._started = False
        self._ray = None

    def __enter__(self):
        try:
            import ray
        except ImportError:
            raise LegosmError("--engine ray needs Ray: pip install -e '.[cluster]'") from None
        self._ray = ray
        env = {"env_vars": {k: "1" for k in THREAD_VARS}}
        kw = dict(runtime_env=env, log_to_driver=False, logging_level="error", configure_logging=True)
        try:
            if self.address:
                ray.init(address=self.address, **kw)
            else:
                ray.init(address="local", num_cpus=self.jobs, include_dashboard=False, **kw)  # a new instance
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"at {self.address}" if self.address else "locally"
            raise LegosmError(f"cannot start or reach a Ray cluster {where}: {' '.join(str(exc).split())}") \
                from None
        self._started = True
        return self

    def __exit__(self, *exc):
        if self._started:
            self._ray.shutdown()
            self._started = False
        return False

    def describe(self) -> str:
        cpus = nodes = "?"
        if self._started:
            cpus = int(self._ray.cluster_resources().get("CPU", 0))
            nodes = sum(1 for n in self._ray.nodes() if n.get("Alive"))
        where = self.address or "local instance"
        return f"Ray ({where}): {cpus} CPU(s) on {nodes} node(s), task retries {self.max_retries}"

    def run(self, jobs: Iterable[BenchJob]) -> Iterator[JobResult]:
        ray = self._ray
        task = ray.remote(num_cpus=1, max_retries=self.max_retries, retry_exceptions=False)(run_job)
        pending = {task.remote(j): j for j in jobs}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    job = pending.pop(ref)
                    try:
                        yield ray.get(ref)
                    except ray.exceptions.RayError as exc:  # the worker died more than max_retries times
                        yield JobResult(job, None, f"Ray task failed after {self.max_retries} retries: "
                                                   f"{' '.join(str(exc).split())[:300]}")
        finally:
            for ref in pending:  # interrupted: do not leave tasks running on the cluster
                ray.cancel(ref, force=True)


def make_executor(engine: str = "process", jobs: int = 1, address: str | None = None, max_retries: int = 3):
    """The executor named ``engine`` (:data:`ENGINES`); use it as a context manager."""
    if engine == "process":
        if address:
            raise LegosmError("--address needs --engine ray")
        return ProcessExecutor(jobs)
    if engine == "ray":
        return RayExecutor(jobs, address, max_retries)
    raise LegosmError(f"--engine: unknown {engine!r}; valid: {', '.join(ENGINES)}")
