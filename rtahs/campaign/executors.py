"""Where a session's runs run when not one after another in its own process: ``LocalPool`` or ``DaskPool``.

Both take runs in plan order and hand back each run's run.json record once its folder is stored;
the runner (``rtahs.campaign.runner``) keeps the journal, the failure limit and the stop signals
the same for both.

- ``LocalPool`` (``--jobs N``): N forked processes on this machine (``rtahs.interrupt.worker_pool``);
  each writes its run's folder itself (``one_run.execute_run``) and re-analyses in place.
- ``DaskPool`` (``--executor dask``): the runs go to Dask workers, a ``distributed.LocalCluster``
  of ``--jobs`` worker processes (one thread each) started here, or the workers of a running
  scheduler (``--scheduler tcp://HOST:PORT``). A worker writes no file: it returns run.json's
  record and the bytes of the run's other files (``one_run.compute_run``), and the client alone
  stores them (``run_folder.store_files``), so the workers need rtahs installed but no shared
  file system. Short runs go several to a Dask task (``one_run.compute_runs``: as many as take
  ``TASK_TARGET_S`` of a worker, by the runs done so far), so that Dask's own cost per task is a
  small part of it. At most two tasks per worker thread are out at once (a worker never waits for
  the client to store a result), taken as they complete (``distributed.as_completed``), so the
  client's memory does not grow with the campaign. A worker that dies loses only the runs of the
  tasks it held: the scheduler gives them to another worker (``distributed.scheduler.allowed-failures``
  times; then their runs are failed, ``KilledWorker``). The workers of a LocalCluster ignore Ctrl-C
  and SIGTERM (the client decides, as with ``--jobs``) and die with the client.

A re-analysis (only the analysis code changed) reads the stored time series, which a Dask worker
cannot see: with ``DaskPool`` the runner does those in its own process.
"""

from __future__ import annotations

import os
import statistics
import time
from collections import deque
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rtahs.campaign.one_run import compute_runs, execute_run, reanalyze_run
from rtahs.campaign.plan import Run
from rtahs.campaign.run_folder import store_files
from rtahs.interrupt import kill_pool, worker_pool

LOCAL, DASK = "local", "dask"
EXECUTORS = (LOCAL, DASK)
DASK_EXTRA = "pip install 'rtahs[dask]'"
TASKS_PER_THREAD = 2  # Dask tasks out at once per worker thread
RUNS_OUT_PER_JOB = 2  # local runs out at once per forked worker (LocalPool)
# Dask's own cost per task (submit, schedule, send back; measured: ~3 ms of the client's CPU and
# ~3.5 ms of the worker's on this machine) is a third of a 20 ms run: short runs go several to a
# task, as many as take about TASK_TARGET_S of a worker (from the runs done so far; one at first),
# at most MAX_RUNS_PER_TASK. A worker that dies loses the runs of its task, which run again.
TASK_TARGET_S = 0.1
MAX_RUNS_PER_TASK = 16
RECENT_RUNS = 32  # the runs whose wall time sets the task's size
CLIENT_CLOSE_TIMEOUT_S = 5.0
# A LocalCluster's workers do not sample their running task's stack every 10 ms (Dask's statistical
# profiler, for its dashboard): it cost a run 25 % more time. Workers of a --scheduler are
# configured by whoever started them (`distributed.worker.profile.enabled: false` there too).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}
CLUSTER_CLOSE_TIMEOUT_S = 1.0  # then a LocalCluster's workers are killed: every result they made is in already


class DaskUnavailable(RuntimeError):
    """``--executor dask`` without dask installed, or a scheduler that cannot be reached (one line)."""


@dataclass(frozen=True)
class DaskSettings:
    """``--executor dask``: a running scheduler's address, or None for a LocalCluster of ``workers`` processes."""

    scheduler: str | None
    workers: int


class LocalPool:
    """``jobs`` forked worker processes; each run's worker writes its folder.

    ``RUNS_OUT_PER_JOB`` runs are out per worker: the next one waits in the pool's queue, so that
    a worker never idles while the parent takes in its last result (324 cases with ``--jobs 2``:
    fewer than two runs active 30 % of the parallel phase with one out per worker, 20 % with two;
    the phase 4.29 -> 3.92 s). Workers take runs first come, first served: when the pool breaks
    (a worker killed), only the first ``jobs`` of its runs out can have started (``unstarted``).
    """

    analyses_here = False  # re-analyses go to the workers like runs

    def __init__(self, jobs: int, provenance: dict[str, Any]) -> None:
        self.jobs, self.slots, self.provenance = jobs, RUNS_OUT_PER_JOB * jobs, provenance
        self.pool = worker_pool(jobs)
        self._order: dict[Future, int] = {}  # the futures out, by when they were submitted
        self._unstarted_taken = False

    def submit(self, run: Run, directory: Path, *, analysis_only: bool) -> Future:
        if analysis_only:
            future = self.pool.submit(reanalyze_run, run, directory)
        else:
            future = self.pool.submit(execute_run, run, directory, realtime=False, provenance=self.provenance)
        self._order[future] = len(self._order)
        return future

    def owns(self, future: Any) -> bool:
        return future in self._order

    def unstarted(self, futures: Iterable[Any]) -> list[Any]:
        """Once this pool broke: its futures among ``futures`` that no worker can have taken (after the
        first ``jobs`` not done, in the order they were submitted), to run again; once per pool."""
        if self._unstarted_taken:
            return []
        self._unstarted_taken = True
        mine = sorted((f for f in futures if f in self._order), key=self._order.__getitem__)
        return mine[self.jobs:]

    def completed(self, futures: Iterable[Future]) -> list[Future]:
        """The futures among ``futures`` that are done, waiting for one at least."""
        return list(wait(list(futures), return_when=FIRST_COMPLETED)[0])

    def record(self, future: Future, run: Run, directory: Path) -> dict[str, Any]:
        """The run.json record of a done run (its worker wrote the folder); raises what the worker raised."""
        record = future.result()  # a broken pool's future stays in the order, for ``unstarted``
        del self._order[future]
        return record

    @staticmethod
    def broken(error: BaseException) -> bool:
        """Whether ``error`` means the pool is gone (a worker died): the runner opens a new one."""
        return isinstance(error, BrokenProcessPool)

    def close(self, *, at_once: bool) -> None:
        if at_once:
            kill_pool(self.pool)
        else:
            self.pool.shutdown(wait=True, cancel_futures=True)


@dataclass(eq=False)
class DaskRun:
    """A run sent to Dask (what ``DaskPool.submit`` returns, the runner's future of it): the
    ``position``-th run of its Dask task (once the task is sent)."""

    run: Run
    position: int = 0


class DaskPool:
    """The runs on Dask workers (module docstring), one or more to a task; the client stores their folders."""

    analyses_here = True  # a worker cannot read the stored time series

    def __init__(self, settings: DaskSettings, provenance: dict[str, Any]) -> None:
        try:
            import distributed

            from rtahs.campaign.dask_worker import QuietWorker, warm
        except ImportError:
            raise DaskUnavailable(f"--executor dask needs dask and distributed: {DASK_EXTRA}") from None
        self.provenance = provenance
        started = time.perf_counter()
        self.cluster: Any = None
        try:
            if settings.scheduler is None:
                self.cluster = distributed.LocalCluster(n_workers=settings.workers, threads_per_worker=1, processes=True,
                                                        dashboard_address=":0", silence_logs=40,  # any free port; logging.ERROR
                                                        config=WORKER_CONFIG)
                self.client = distributed.Client(self.cluster, set_as_default=False)
                self.client.register_plugin(QuietWorker(os.getpid()), name="rtahs-quiet-worker")
            else:
                self.client = distributed.Client(settings.scheduler, set_as_default=False, timeout=10)
        except (OSError, TimeoutError) as error:
            self.close(at_once=True)
            what = f"--scheduler {settings.scheduler}: cannot reach the Dask scheduler" if settings.scheduler else "cannot start a LocalCluster"
            raise DaskUnavailable(f"{what}: {type(error).__name__}: {' '.join(str(error).split())}") from None
        threads = sum(self.client.nthreads().values())
        if threads == 0:
            self.close(at_once=True)
            raise DaskUnavailable(f"--scheduler {settings.scheduler}: the Dask scheduler has no workers")
        self.threads, self.workers = threads, len(self.client.nthreads())
        self._max_tasks = TASKS_PER_THREAD * threads
        self.startup_s = time.perf_counter() - started  # the cluster's own life (``make bench`` leaves it out), with close_s
        self.close_s = 0.0
        # results fetched by the client's own thread as runs complete, while this one stores the
        # previous ones (a worker busy with a run answers slowly: it holds the GIL); the client's
        # loop named, since no default client is set
        self._completed = distributed.as_completed(loop=self.client.loop, with_results=True, raise_errors=False)
        self._results: dict[DaskRun, tuple[str, Any]] = {}  # done runs -> (their task's status, what it gave for them)
        self._filling: list[DaskRun] = []  # submitted runs not sent yet: the next task
        self._tasks: dict[Any, list[DaskRun]] = {}  # tasks out -> their runs
        self._run_walls: deque[float] = deque(maxlen=RECENT_RUNS)
        self._warm = warm
        self.warmed: set[str] = set()  # procedure kinds every worker has run once
        self.warm_up_s = 0.0

    def timing(self) -> dict[str, float]:
        """Seconds the cluster took to start (connect, for a scheduler), to warm its workers and to close."""
        return {"dask_start_s": self.startup_s, "dask_warm_up_s": self.warm_up_s, "dask_close_s": self.close_s}

    def describe(self) -> str:
        """One line: where the runs go, and how long the cluster took to start."""
        where = f"a LocalCluster of {self.workers} worker process(es)" if self.cluster is not None else f"{self.client.scheduler.address}"
        return f"dask: runs on {where}, {self.threads} thread(s) (connected in {self.startup_s:.1f} s)"

    def warm_up(self, runs: Iterable[Run]) -> float:
        """Every worker runs the first of ``runs`` of each procedure kind not run yet, dropping
        what it made (``dask_worker.warm``): its imports and compiled code are loaded before the
        campaign's runs come, as a forked worker inherits them. Returns the seconds it took."""
        first: dict[str, Run] = {}
        for run in runs:
            if run.procedure not in self.warmed:
                first.setdefault(run.procedure, run)
        if not first:
            return 0.0
        started = time.perf_counter()
        self.client.run(self._warm, list(first.values()))
        self.warmed.update(first)
        self.warm_up_s = time.perf_counter() - started
        return self.warm_up_s

    @property
    def slots(self) -> int:
        """How many runs may be out now: those out (filling a task, or in one), and one more while fewer
        than ``TASKS_PER_THREAD`` tasks per worker thread are."""
        runs_out = len(self._filling) + sum(len(runs) for runs in self._tasks.values())
        return runs_out + (len(self._tasks) < self._max_tasks)

    def runs_per_task(self) -> int:
        """As many runs as take ``TASK_TARGET_S`` of a worker, by the median of the recent ones (one before any is done)."""
        if not self._run_walls:
            return 1
        return max(1, min(MAX_RUNS_PER_TASK, int(TASK_TARGET_S / max(statistics.median(self._run_walls), 1e-6))))

    def submit(self, run: Run, directory: Path, *, analysis_only: bool) -> DaskRun:
        assert not analysis_only, "re-analyses are done in the client (analyses_here)"
        sent = DaskRun(run)
        self._filling.append(sent)
        if len(self._filling) >= self.runs_per_task():
            self._send()
        return sent

    def _send(self) -> None:
        """The runs filling the next task go, as one task (none: nothing)."""
        runs, self._filling = self._filling, []
        if not runs:
            return
        task = self.client.submit(compute_runs, [sent.run for sent in runs], provenance=self.provenance, pure=False,
                                  key=f"runs-{runs[0].run.run_id}-{len(runs)}-{time.monotonic_ns()}")
        for position, sent in enumerate(runs):
            sent.position = position
        self._tasks[task] = runs
        self._completed.add(task)

    def completed(self, futures: Iterable[Any]) -> list[DaskRun]:
        """The runs done since the last call (``futures`` are the ones out: the same set), waiting for
        one at least; a part-filled task goes first (no further run may come to fill it)."""
        self._send()
        done: list[DaskRun] = []
        for task, result in self._completed.next_batch(block=True):
            runs = self._tasks.pop(task)
            status = task.status
            task.release()
            for sent in runs:
                self._results[sent] = (status, result[sent.position] if status == "finished" else result)
            done += runs
        return done

    def record(self, future: DaskRun, run: Run, directory: Path) -> dict[str, Any]:
        """Store a done run's folder from what its worker returned; its run.json record. Raises
        what its task raised (``KilledWorker``: its workers kept dying; a cancelled task's error)."""
        status, result = self._results.pop(future)
        if status == "error":
            _, error, traceback = result
            raise error.with_traceback(traceback)
        if isinstance(result, BaseException):
            raise result
        record, files = result
        store_files(directory, files, record)
        self._run_walls.append(float(record.get("timing", {}).get("run_wall_s", 0.0)))
        return record

    @staticmethod
    def broken(error: BaseException) -> bool:
        return False  # a worker that died is replaced by its nanny or the cluster; the scheduler carries on

    @staticmethod
    def owns(future: Any) -> bool:
        return True

    @staticmethod
    def unstarted(futures: Iterable[Any]) -> list[Any]:
        return []  # never broken: the scheduler gives a dead worker's tasks to another

    def close(self, *, at_once: bool) -> None:
        """Let go of the workers (a closed client's runs are dropped by the scheduler); a LocalCluster's
        processes end (``at_once``: nothing waits for the runs in flight, which are lost anyway)."""
        client, cluster = getattr(self, "client", None), self.cluster
        self.client, self.cluster = None, None  # closed once
        started = time.perf_counter()
        try:
            if client is not None:
                client.close(timeout=CLIENT_CLOSE_TIMEOUT_S)
            if cluster is not None:
                cluster.close(timeout=CLUSTER_CLOSE_TIMEOUT_S)
        except (TimeoutError, OSError):  # a scheduler gone or slow to answer: nothing of ours is left there
            pass
        if client is not None:
            self.close_s = time.perf_counter() - started


