"""Where candidates run: local worker processes, or Ray tasks on a cluster.

Both pools take a generation as a list of ``(index, x)`` jobs and return the evaluations in
the same order, whatever order they finish in, so the search does not depend on scheduling.
A worker that dies loses only the candidate it was running: :class:`LocalPool` starts a new
process and runs that candidate again; :class:`RayPool` leaves it to Ray's task retries
(``max_retries``). A candidate whose worker dies :data:`MAX_ATTEMPTS` times is scored as failed.
A candidate whose evaluation raises (a bug, memory that ran out: not a worker that died) ends
the search: running it again would raise again. :class:`LocalPool` raises it in the parent as
:class:`CandidateRaised` (a :class:`~hexcpg.errors.HexcpgError` the worker raised stays one).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import socket
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection, wait
from typing import Any, Protocol, cast

import numpy as np

from ..errors import HexcpgError, ParameterError
from ..workers import worker_context
from .objective import Evaluation, Problem, evaluate, evaluate_many, failed_evaluation

MAX_ATTEMPTS = 3  # runs of one candidate before a dying worker counts against it
# More local workers than this many per CPU only time-share the CPUs, each a process
# with its own interpreter and MuJoCo model (--workers 100000 would fork-bomb the machine).
MAX_WORKERS_PER_CPU = 4
RAY_CONNECT_TIMEOUT_S = 5.0  # reachability check of a Ray address, before ray.init

Job = tuple[int, np.ndarray | None]
EvaluateFn = Callable[[Problem, int, np.ndarray | None], Evaluation]


class Pool(Protocol):
    """Runs a generation; ``reruns`` counts candidates run again after their worker died."""

    reruns: int
    workers: int

    def map(self, fn: EvaluateFn, problem: Problem, jobs: Sequence[Job]) -> list[Evaluation]: ...
    def close(self) -> None: ...


class CandidateRaised(RuntimeError):
    """A candidate's evaluation raised ``kind`` (the exception's type name) with ``message``;
    ``worker_traceback`` is the worker's traceback text (shown with HEXCPG_DEBUG=1)."""

    def __init__(self, index: int, kind: str, message: str, worker_traceback: str = ""):
        self.index, self.kind, self.message = index, kind, message
        super().__init__(f"candidate {index} raised {kind}: {message}")
        if worker_traceback:
            self.add_note(f"in the worker:\n{worker_traceback}")


def _worker(conn: Connection, fn: EvaluateFn, problem: Problem) -> None:
    """A worker process: evaluate each (index, x) received until None; an exception is sent
    back (as data: it may not pickle) for the parent to end the search with."""
    while True:
        job = conn.recv()
        if job is None:
            return
        try:
            result: Evaluation | list[Evaluation] | tuple[str, str, str, bool] = (
                _evaluate_unit(fn, problem, job) if isinstance(job, list) else fn(problem, *job)
            )
        except Exception as exc:
            result = (type(exc).__name__, str(exc), traceback.format_exc(), isinstance(exc, HexcpgError))
        conn.send(result)


def _evaluate_unit(fn: EvaluateFn, problem: Problem, jobs: list[Job]) -> list[Evaluation]:
    """Several candidates in one worker: :func:`~.objective.evaluate`'s in one batch of rollouts
    (:func:`~.objective.evaluate_many`, the same evaluations), any other ``fn`` one by one."""
    if fn is evaluate:
        return evaluate_many(problem, jobs)
    return [fn(problem, *job) for job in jobs]


def max_workers() -> int:
    """The most local workers: :data:`MAX_WORKERS_PER_CPU` per CPU of this machine."""
    return (os.cpu_count() or 1) * MAX_WORKERS_PER_CPU


class LocalPool:
    """``workers`` local processes (:func:`hexcpg.workers.worker_context`: nothing of the parent's
    state is shared; they see the environment of this process when its first pool started).

    Every worker starts with the first generation (the base walk's): a worker's start-up (its
    imports, then loading the compiled kernels on its first candidate) costs several candidates'
    time (``benchmarks/bench_optimize.py`` measures it), which a worker started only with the
    next generation would add to the run.
    """

    def __init__(self, workers: int = 1, batch: int = 1):
        if int(batch) != batch or batch < 1:
            raise ParameterError("--batch", batch, "a whole number >= 1 of candidates a worker walks together")
        self.batch = int(batch)
        if int(workers) != workers or not 1 <= workers <= max_workers():
            raise ParameterError(
                "--workers",
                workers,
                f"a whole number in 1..{max_workers()} ({MAX_WORKERS_PER_CPU} per CPU of this machine's "
                f"{os.cpu_count() or 1}: more only time-share them)",
            )
        self.workers = int(workers)
        self.reruns = 0
        self._ctx = worker_context()
        self._procs: dict[Connection, mp.process.BaseProcess] = {}
        self._key: tuple[EvaluateFn, Problem] | None = None

    def _start(self, fn: EvaluateFn, problem: Problem) -> None:
        parent, child = self._ctx.Pipe()
        p = self._ctx.Process(target=_worker, args=(child, fn, problem), daemon=True)
        p.start()
        child.close()
        self._procs[parent] = p

    def map(self, fn: EvaluateFn, problem: Problem, jobs: Sequence[Job]) -> list[Evaluation]:
        """The evaluations of ``jobs``, in order; with ``batch`` > 1, each worker takes up to ``batch``
        candidates at once and walks their rollouts together (:func:`~.objective.evaluate_many`)."""
        if self.batch == 1:
            return cast(list[Evaluation], self._map(fn, problem, list(jobs)))
        size = min(self.batch, max(1, -(-len(jobs) // self.workers)))  # every worker gets some
        units = [list(jobs[i : i + size]) for i in range(0, len(jobs), size)]
        return [e for got in self._map(fn, problem, units) for e in cast(list[Evaluation], got)]

    def _map(self, fn: EvaluateFn, problem: Problem, jobs: Sequence[Job | list[Job]]) -> list[Any]:
        if self._key != (fn, problem):  # workers are built for one problem
            self.close()
            self._key = (fn, problem)
        while len(self._procs) < self.workers:  # all at once: their start-up overlaps the first job
            self._start(fn, problem)
        results: dict[int, Evaluation | list[Evaluation]] = {}
        attempts = dict.fromkeys(range(len(jobs)), 0)
        todo = deque(range(len(jobs)))
        busy: dict[Connection, int] = {}
        idle = deque(self._procs)
        while todo or busy:
            while todo and idle:
                conn, i = idle.popleft(), todo.popleft()
                attempts[i] += 1
                conn.send(jobs[i])
                busy[conn] = i
            sentinels = {self._procs[c].sentinel: c for c in busy}
            for ready in wait([*busy, *sentinels]):
                conn = ready if isinstance(ready, Connection) else sentinels[ready]  # type: ignore[index]
                if conn not in busy:  # already handled through its other handle
                    continue
                i = busy.pop(conn)
                try:
                    got = conn.recv()
                except (EOFError, OSError):  # the worker died: only its candidate is lost
                    got = None
                if isinstance(got, tuple):  # the candidate raised: it would raise again, end here
                    kind, message, worker_tb, ours = got
                    for other in busy:  # the others' candidates are moot: do not wait for them
                        self._procs[other].terminate()
                    self.close()
                    first = _first(jobs[i])
                    if ours:
                        raise HexcpgError(f"candidate {first}: {message}")
                    raise CandidateRaised(first, kind, message, worker_tb)
                if got is not None:
                    results[i] = got
                    idle.append(conn)
                    continue
                self._procs.pop(conn).join(timeout=1.0)
                conn.close()
                if attempts[i] < MAX_ATTEMPTS:
                    self.reruns += len(jobs[i]) if isinstance(jobs[i], list) else 1  # candidates run again
                    todo.appendleft(i)
                else:
                    results[i] = _died(problem, jobs[i])
                self._start(fn, problem)
                idle.append(next(reversed(self._procs)))
        return [results[i] for i in range(len(jobs))]

    @property
    def pids(self) -> tuple[int, ...]:
        """The worker processes' ids (a benchmark reads their CPU and run-queue times)."""
        return tuple(int(p.pid) for p in self._procs.values() if p.pid is not None)

    def close(self) -> None:
        for conn, p in self._procs.items():
            try:
                conn.send(None)
            except OSError:
                pass
            p.join(timeout=5.0)
            if p.is_alive():
                p.terminate()
            conn.close()
        self._procs.clear()


def _first(unit: Job | list[Job]) -> int:
    """The first candidate's index of a job or of a unit of jobs."""
    return unit[0][0] if isinstance(unit, list) else unit[0]


def _died(problem: Problem, unit: Job | list[Job]) -> Evaluation | list[Evaluation]:
    """The evaluations of a job (or a unit of jobs) whose worker died :data:`MAX_ATTEMPTS` times."""
    if isinstance(unit, list):
        return [cast(Evaluation, _died(problem, job)) for job in unit]
    index, x = unit
    params = problem.space.decode(x) if x is not None else {}
    return failed_evaluation(index, params, f"its worker died {MAX_ATTEMPTS} times")


def check_ray_address(address: str) -> None:
    """Refuse an address where no Ray cluster answers (TCP connect within a few seconds)."""
    hostport = address.split("://", 1)[-1]
    host, colon, port = hostport.rpartition(":")
    if not colon or not port.isdigit() or not host:
        raise ParameterError("--ray", address, "auto or HOST:PORT of a running Ray cluster's head")
    try:
        socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as e:
        raise ParameterError("--ray", address, f"the address of a running Ray cluster (cannot connect: {e})") from None


class RayPool:
    """Each candidate a Ray task (``ray.remote``, ``max_retries``), results gathered by index.

    ``address``: ``"auto"`` (a cluster running on this machine), ``HOST:PORT`` of a head node,
    or None to use the Ray instance already initialised in this process (e.g. a test's
    ``ray.init(num_cpus=2)``), else to start a local one.
    """

    def __init__(self, address: str | None = "auto"):
        import ray

        self.reruns = 0  # Ray retries dead workers' tasks itself and does not report them
        self._own = False
        if not ray.is_initialized():
            if address not in (None, "auto"):
                check_ray_address(address)
            try:
                ray.init(address=address, log_to_driver=False, include_dashboard=False)
            except ConnectionError as e:
                raise ParameterError("--ray", address, f"the address of a running Ray cluster ({e})") from None
            self._own = True
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        self._task: Any = None

    def map(self, fn: EvaluateFn, problem: Problem, jobs: Sequence[Job]) -> list[Evaluation]:
        import ray

        task = ray.remote(max_retries=MAX_ATTEMPTS - 1, num_cpus=1)(fn)
        ref = ray.put(problem)
        refs = [task.remote(ref, index, x) for index, x in jobs]
        out = []
        for (index, x), r in zip(jobs, refs):
            try:
                out.append(ray.get(r))
            except (ray.exceptions.WorkerCrashedError, ray.exceptions.RayTaskError) as e:
                params = problem.space.decode(x) if x is not None else {}
                out.append(failed_evaluation(index, params, f"ray task failed: {type(e).__name__}"))
        return out

    def close(self) -> None:
        import ray

        if self._own and ray.is_initialized():
            ray.shutdown()


__all__ = [
    "Pool",
    "LocalPool",
    "RayPool",
    "CandidateRaised",
    "check_ray_address",
    "max_workers",
    "MAX_ATTEMPTS",
    "MAX_WORKERS_PER_CPU",
]
