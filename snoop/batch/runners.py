"""Where the cases of a batch run: :class:`InProcess` (``--jobs 1``), :class:`LocalPool`
(``--jobs N``: worker processes on this machine), :class:`AutoPool` (the default
``--jobs``) or :class:`DaskCluster` (``--scheduler ADDRESS``). Each runner's :meth:`run`
takes the tasks and yields one :class:`~snoop.batch.work.CaseOutcome` per task as the
cases finish; all of them run :func:`snoop.batch.work.run_task`.

The default ``--jobs`` (:class:`AutoPool`) starts in this process and starts worker
processes only when the work left is worth their start-up, which takes
WORKER_START_SECONDS (a worker's fork server imports snoop first). Before each case it
estimates the work left: CASE_SECONDS + CASE_SECONDS_PER_BYTE x input bytes per case
(:func:`estimated_seconds`), scaled by measured / estimated time of the cases already
screened here (so the first case's time corrects the size estimate). When k workers
(the cores, at most one per case left) would finish sooner, WORKER_START_SECONDS +
work / (k x WORKER_SHARE) < work (:func:`workers_worth`), the cases left go to a
:class:`LocalPool` of k workers; otherwise the next case runs here. A batch of large
cases so starts its workers at once, a dozen small ones (about a second of work) never.
With ``case_timeout`` the default keeps workers from the start (a case in this process
cannot be timed out): :mod:`snoop.batch.run` gives it a :class:`LocalPool`.

Failures stay with their case. A worker process that dies (killed, out of memory) is
replaced and its case tried once more, then recorded as WORKER_DIED; a case running
longer than ``case_timeout`` seconds is recorded as TIMEOUT and its worker replaced.
On Ctrl-C (KeyboardInterrupt in :meth:`run`) the workers are stopped.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
import queue
import signal
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from snoop.batch.work import DONE, TIMEOUT, WORKER_DIED, CaseOutcome, CaseTask, run_task, worker_init
from snoop.errors import EXIT_INTERNAL, UsageError

BLAS_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
POLL = 0.5                 # seconds between looks at the clock while a worker starts
CONNECT_TIMEOUT = 30       # seconds to reach a Dask scheduler
GATHER_TIMEOUT = 30        # seconds to fetch a finished case's outcome from its Dask worker
STARTED_TOPIC = "snoop-case-started"

# The default --jobs (AutoPool, see the module doc), measured on the development machine
# (2 cores, shared; python benchmarks/batch.py):
WORKER_START_SECONDS = 1.5      # starting the workers until they screen: 1.4-1.6 s from LocalPool.run to
                                # the first outcome of a tiny case (the fork server imports snoop)
WORKER_SHARE = 0.8              # the share of a core a worker gets: two processes do 1.5-1.8x the work of one
CASE_SECONDS = 0.02             # a case's time apart from its size (reading, writing its result) ...
CASE_SECONDS_PER_BYTE = 3.5e-6  # ... plus this per byte of its input files: planar and aerial cases of
                                # 8-180 kB took 2.2-6.9 us per byte (0.05-1.1 s), mean 3.5


def timeout_reason(seconds: float) -> str:
    return f"time-out: still running after {seconds:g} s (--case-timeout); its worker was stopped"


def died_reason(attempts: int, dask: bool = False) -> str:
    tries = "every attempt (Dask's allowed-failures)" if dask else ("both attempts" if attempts > 1 else "its attempt")
    return f"its worker process died on {tries}: killed, out of memory or crashed"


def failed(task: CaseTask, status: str, reason: str, attempts: int = 1, seconds: float = 0.0) -> CaseOutcome:
    """The outcome of a case that did not come back from its worker."""
    return CaseOutcome(task.index, status, EXIT_INTERNAL, f"{task.path}: {reason}", attempts=attempts,
                       seconds=seconds, started=time.time() - seconds if seconds else 0.0)


def largest_first(tasks) -> list:
    """The tasks by input size, the largest first (longest processing time first: no big
    case starts last while the other workers wait; results do not depend on the order)."""
    return sorted(tasks, key=lambda t: (-t.inputs.size, t.index))


def estimated_seconds(task: CaseTask) -> float:
    """A case's screening time in one process, estimated from its input bytes."""
    return CASE_SECONDS + CASE_SECONDS_PER_BYTE * task.inputs.size


def workers_worth(seconds: float, cases: int, most: int) -> int:
    """How many worker processes to start for ``cases`` cases that take ``seconds`` in
    this process, at most ``most``: 0 when screening them here is as fast."""
    k = min(most, cases)
    speed = k * WORKER_SHARE
    if k < 2 or speed <= 1:
        return 0
    return k if WORKER_START_SECONDS + seconds / speed < seconds else 0


class InProcess:
    """Every case in this process, one after the other (``--jobs 1``); ``progress``:
    task -> the screening's progress callback, or None."""

    def __init__(self, progress=None):
        self.progress = progress

    def run(self, tasks):
        for task in tasks:
            yield run_task(task, progress=self.progress(task) if self.progress else None)


class AutoPool:
    """The default ``--jobs``: the cases in this process until the work left is worth
    starting worker processes, then the rest on at most ``jobs`` of them (see the module
    doc). ``in_process``: how many cases ran here; ``workers``: how many workers were
    started (0: none)."""

    def __init__(self, jobs: int):
        self.jobs, self.in_process, self.workers = jobs, 0, 0

    def run(self, tasks):
        todo = deque(tasks)
        spent = guessed = 0.0              # measured and estimated seconds of the cases run here
        while todo:
            left = sum(estimated_seconds(t) for t in todo)
            if guessed > 0:
                left *= spent / guessed
            self.workers = workers_worth(left, len(todo), self.jobs)
            if self.workers:
                yield from LocalPool(self.workers).run(largest_first(todo))
                return
            task = todo.popleft()
            outcome = run_task(task)
            self.in_process += 1
            spent, guessed = spent + outcome.seconds, guessed + estimated_seconds(task)
            yield outcome


def _context():
    """Workers fork from a server process that has imported snoop once (forkserver; it
    holds no threads, unlike this process), so a new or replaced worker starts at once;
    spawn where there is no forkserver."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["snoop.batch.work"])
    return ctx


@contextlib.contextmanager
def _one_blas_thread():
    """The BLAS variables set to 1 for the processes started inside (the numerical
    libraries read them when they load: in the fork server, or in a spawned worker)."""
    saved = {k: os.environ.get(k) for k in BLAS_VARIABLES}
    os.environ.update({k: "1" for k in BLAS_VARIABLES})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Slot:
    """One worker process: a single-worker ProcessPoolExecutor, so that a worker that
    dies or is stopped takes only its own case with it."""

    def __init__(self):
        self.executor = self.future = self.task = self._pid = None
        self.ready_at = self.submitted_at = None
        self.killed = False

    def start(self) -> None:
        with _one_blas_thread():
            self.executor = ProcessPoolExecutor(1, mp_context=_context(), initializer=worker_init)
            self._pid = self.executor.submit(os.getpid)       # spawns the worker now
        self.ready_at, self.killed = None, False
        self._pid.add_done_callback(lambda f: setattr(self, "ready_at", time.monotonic()))

    def submit(self, task: CaseTask) -> None:
        self.task, self.submitted_at = task, time.monotonic()
        self.future = self.executor.submit(run_task, task, isolated=True)

    def deadline(self, timeout: float | None) -> float | None:
        """When the running case times out (the clock starts once the worker is up)."""
        if timeout is None or self.task is None or self.killed:
            return None
        if self.ready_at is None:
            return time.monotonic() + POLL
        return max(self.ready_at, self.submitted_at) + timeout

    def running_for(self) -> float:
        """Seconds since the running case started (0 before the worker is up)."""
        if self.ready_at is None:
            return 0.0
        return time.monotonic() - max(self.ready_at, self.submitted_at)

    def kill(self) -> None:
        """Stop the worker (its case's future fails with BrokenProcessPool)."""
        self.killed = True
        with contextlib.suppress(Exception):
            os.kill(self._pid.result(timeout=5), signal.SIGKILL)

    def restart(self) -> None:
        self.stop()
        self.start()

    def stop(self) -> None:
        if self.executor is None:
            return
        if self.task is not None and not self.future.done():
            self.kill()
        self.executor.shutdown(wait=True, cancel_futures=True)
        self.executor = self.future = self.task = None


class LocalPool:
    """``jobs`` worker processes on this machine (see the module doc)."""

    def __init__(self, jobs: int, case_timeout: float | None = None):
        self.jobs, self.case_timeout = jobs, case_timeout

    def run(self, tasks):
        todo = deque(tasks)
        slots = [_Slot() for _ in range(min(self.jobs, len(todo)))]
        running = {}
        try:
            for slot in slots:
                slot.start()
            while todo or running:
                for slot in slots:
                    if slot.task is None and todo:
                        slot.submit(todo.popleft())
                        running[slot.future] = slot
                deadlines = [d for d in (s.deadline(self.case_timeout) for s in running.values()) if d is not None]
                wait_for = max(0.0, min(deadlines) - time.monotonic()) if deadlines else None
                done, _ = wait(list(running), timeout=wait_for, return_when=FIRST_COMPLETED)
                for future in done:
                    slot = running.pop(future)
                    outcome = self._collect(slot, todo)
                    if outcome is not None:
                        yield outcome
                now = time.monotonic()
                for slot in running.values():
                    d = slot.deadline(self.case_timeout)
                    if d is not None and slot.ready_at is not None and d <= now:
                        slot.kill()
        finally:
            for slot in slots:
                slot.stop()

    def _collect(self, slot: _Slot, todo: deque) -> CaseOutcome | None:
        """The outcome of the slot's finished case, or None when it is tried again."""
        task, future = slot.task, slot.future
        slot.task = None
        try:
            return future.result()
        except BrokenProcessPool:
            killed, seconds = slot.killed, slot.running_for()
            slot.restart()
            if killed:
                return failed(task, TIMEOUT, timeout_reason(self.case_timeout), task.attempt, seconds)
            if task.attempt == 1:
                task.attempt = 2
                todo.appendleft(task)
                return None
            return failed(task, WORKER_DIED, died_reason(task.attempt), task.attempt, seconds)
        except Exception as exc:       # the outcome did not come back (a bug)
            return failed(task, DONE, f"internal error: {type(exc).__name__}: {exc}")


def _dask_task(task: CaseTask) -> CaseOutcome:
    """What a Dask worker runs: says when the case starts (for the time-out), screens it."""
    from distributed import get_worker
    worker = get_worker()
    worker.log_event(STARTED_TOPIC, {"task": worker.get_current_task(), "worker": worker.address})
    return run_task(task, isolated=True, worker=worker.address)


class DaskCluster:
    """The cases as tasks of an existing ``dask.distributed`` cluster (``Client(address)``).

    The scheduler itself retries a case whose worker died (its ``allowed-failures``,
    default 3), then the case is recorded as WORKER_DIED. The time-out clock of a case
    starts when a worker begins it (the task says so, topic STARTED_TOPIC) and stops
    when that worker is gone; a case over its time-out is recorded as TIMEOUT,
    cancelled, and its worker restarted (Dask cannot stop a running task otherwise)."""

    def __init__(self, address: str, case_timeout: float | None = None):
        try:
            from distributed import Client
            from distributed.comm.addressing import parse_address, parse_host_port
        except ImportError:
            raise UsageError("--scheduler needs dask.distributed: pip install 'snoop-qa[dask]'") from None
        try:       # before Client: a half-made Client hangs at exit
            scheme, where = parse_address(address, strict=False)
            if scheme in ("tcp", "tls"):
                parse_host_port(where)
        except ValueError as exc:
            raise UsageError(f"--scheduler {address}: not an address of a scheduler ({exc})") from None
        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"--scheduler {address}: cannot connect ({exc})") from None
        self.case_timeout = case_timeout
        self.running = {}                # Dask key -> (time.monotonic() of its start, worker address)
        self.attempts = {}               # Dask key -> how often a worker began it (at least)

    def _started(self, event) -> None:
        _, msg = event
        self.running[msg["task"]] = (time.monotonic(), msg["worker"])
        self.attempts[msg["task"]] = self.attempts.get(msg["task"], 0) + 1

    def run(self, tasks):
        self.client.subscribe_topic(STARTED_TOPIC, self._started)
        finished = queue.Queue()
        futures = {}
        for t in tasks:
            f = self.client.submit(_dask_task, t, key=f"snoop-case-{t.index}-{t.key[7:23]}", pure=False)
            futures[f] = t
            f.add_done_callback(finished.put)
        pending = set(futures)
        try:
            while pending:
                try:
                    f = finished.get(timeout=self._next_deadline(pending))
                except queue.Empty:
                    f = None
                if f in pending:
                    outcome = self._collect(f, futures[f], finished)
                    if outcome is not None:
                        pending.discard(f)
                        f.release()            # a worker that dies later takes nothing of ours with it
                        yield outcome
                for f in self._overdue(pending):
                    pending.discard(f)
                    yield self._stop(f, futures[f])
        finally:
            if pending:
                self.client.cancel(list(pending), force=True)
            self.client.unsubscribe_topic(STARTED_TOPIC)

    def _collect(self, f, task: CaseTask, finished: queue.Queue) -> CaseOutcome | None:
        """The outcome of the finished future ``f``; None when its result was lost with
        its worker before it reached us (Dask computes it again; ``f`` comes back)."""
        from distributed.client import FutureCancelledError
        from distributed.scheduler import KilledWorker

        attempts = max(1, self.attempts.get(f.key, 0))
        try:
            outcome = f.result(timeout=GATHER_TIMEOUT)
        except TimeoutError:
            f.add_done_callback(finished.put)
            return None
        except KilledWorker:
            return failed(task, WORKER_DIED, died_reason(attempts, dask=True), attempts)
        except FutureCancelledError:
            return failed(task, DONE, "internal error: its Dask task was cancelled")
        except Exception as exc:   # the outcome did not come back (a bug)
            return failed(task, DONE, f"internal error: {type(exc).__name__}: {exc}")
        outcome.attempts = attempts
        return outcome

    def _next_deadline(self, pending) -> float:
        """Seconds until the first running case times out (at most POLL)."""
        ends = [self.running[f.key][0] + self.case_timeout for f in pending
                if self.case_timeout is not None and f.key in self.running]
        return min([POLL] + [max(0.01, e - time.monotonic()) for e in ends])

    def _overdue(self, pending) -> list:
        """The futures past their time-out; a case whose worker no longer runs it (it
        died, the scheduler gives the case to another) stops its clock instead."""
        if self.case_timeout is None:
            return []
        now = time.monotonic()
        late = [f for f in pending if f.key in self.running and now - self.running[f.key][0] > self.case_timeout]
        if not late:
            return []
        where = {key: w for w, keys in self.client.processing().items() for key in keys}
        out = []
        for f in late:
            if where.get(f.key) == self.running[f.key][1]:
                out.append(f)
            else:
                self.running.pop(f.key, None)
        return out

    def _stop(self, future, task) -> CaseOutcome:
        """Record ``task`` as timed out, cancel it and restart its worker."""
        start, worker = self.running.pop(future.key)
        seconds = time.monotonic() - start
        self.client.cancel([future], force=True)
        self._restart(worker)
        return failed(task, TIMEOUT, timeout_reason(self.case_timeout), self.attempts.get(future.key, 1), seconds)

    def _restart(self, worker: str) -> None:
        """Restart ``worker`` through its nanny, without waiting for it to come back
        (Client.restart_workers waits until the cluster has as many workers as before,
        which it may not have while other workers are restarting)."""
        with contextlib.suppress(Exception):
            self.client.sync(self.client.scheduler.restart_workers, workers=[worker], timeout=30,
                             wait_for_workers=False, on_error="return",
                             stimulus_id=f"snoop-case-timeout-{time.time()}")

    def close(self) -> None:
        self.client.close()
