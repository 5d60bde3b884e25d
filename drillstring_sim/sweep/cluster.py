"""The Dask side of sweeps and ``validate``: a client on a LocalCluster or a running scheduler,
and one loop that submits tasks and hands back each result as it finishes.

- :func:`dask_client`: without an address, a :class:`distributed.LocalCluster` of single-threaded
  worker processes (one per usable core by default) bound to 127.0.0.1; with an address
  (``tcp://host:8786``), that cluster. Workers get :data:`~.case.THREAD_ENV` (one BLAS / OpenMP /
  numba thread): as the nanny's environment on the LocalCluster, through a worker plugin on a
  running cluster (effective for libraries the worker has not loaded yet; start external workers
  with the variables set too, see docs/sweeps.md).
- :func:`warm_up`: one pinned task per worker (:func:`~.case.warm_worker`) that imports the
  package and loads the compiled model kernels, so that a sweep's first cases do not pay for it
  and its timing starts on a warm cluster.
- :func:`run_tasks`: submit ``(key, function, args)`` tasks, the costliest first, no more in
  flight than the cluster has threads, and call ``on_result(key, value)`` as each completes
  (harvested with ``as_completed``; a task that raised, or whose worker died, gives its
  exception as value), with the number of tasks running (from the tasks' "start" events) for
  the progress display.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import os
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from drillstring_sim.sweep.case import PROGRESS_TOPIC, THREAD_ENV, limit_threads, warm_worker

CONNECT_TIMEOUT_S = 30.0
POLL_S = 0.5
WARM_UP_TIMEOUT_S = 300.0  # the first run after an install compiles the kernels (~10 s idle)
# Every case task's key starts with this, so that the cases form one Dask task group (one
# colour in the dashboard's task stream, one duration estimate), which Dask treats as "root-ish"
# once it outnumbers twice the threads: queued on the scheduler and handed to a worker when it
# has a free thread, in priority order. (Keys of their own would make a group per case: then
# every case goes to a worker's queue at submission, and a worker that finishes early idles
# unless work stealing happens to move a case over.)
TASK_KEY_PREFIX = "drillstring_sim_case"
# The LocalCluster's scheduler hands a worker a queued case only when it has a free thread
# (default 1.1: ceil(1.1 x 1 thread) = 2 cases each, so at the end of a sweep one worker can
# sit idle while another still holds a case in its queue).
LOCAL_SCHEDULER_CONFIG = {"distributed.scheduler.worker-saturation": 1.0}
DEFAULT_DASHBOARD = "127.0.0.1:8787"  # taken: Dask picks a free port and says so


class ClusterError(RuntimeError):
    """No Dask cluster could be started or reached (one line: where and why)."""


def default_workers() -> int:
    """Worker processes of the default LocalCluster: one per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _single_thread_plugin() -> Any:
    from distributed.diagnostics.plugin import WorkerPlugin

    class SingleThreaded(WorkerPlugin):
        """Sets :data:`THREAD_ENV` in every worker of a running cluster."""

        name = "drillstring-sim-single-threaded"

        def setup(self, worker: Any) -> None:
            os.environ.update(THREAD_ENV)

    return SingleThreaded()


@dataclass
class ClusterInfo:
    """What the client is connected to (for the log and the JSON summary)."""

    scheduler: str
    local: bool
    workers: int
    threads: int
    dashboard: str | None


def _info(client: Any, local: bool) -> ClusterInfo:
    nthreads = client.nthreads()
    try:
        dashboard = client.dashboard_link or None
    except Exception:  # no dashboard (bokeh missing or disabled)
        dashboard = None
    return ClusterInfo(
        scheduler=str(client.scheduler.address),
        local=local,
        workers=len(nthreads),
        threads=int(sum(nthreads.values())),
        dashboard=dashboard,
    )


@contextlib.contextmanager
def dask_client(
    scheduler: str | None = None,
    workers: int | None = None,
    dashboard_address: str | None = DEFAULT_DASHBOARD,
) -> Iterator[tuple[Any, ClusterInfo]]:
    """A Dask client and what it is connected to; the LocalCluster (if any) ends with it.

    ``scheduler``: address of a running scheduler; None: a LocalCluster of ``workers``
    single-threaded processes (default :func:`default_workers`). Raises :class:`ClusterError`.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise ClusterError(
            f"Dask is not installed ({exc}); install the sweep extra: pip install '.[sweep]'"
        ) from None
    limit_threads()  # inherited by LocalCluster workers (the nanny env below says it again)
    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
        try:
            client.register_plugin(_single_thread_plugin())
            yield client, _info(client, local=False)
        finally:
            client.close()
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise ClusterError(f"--workers {n}: need at least 1 worker")
    import dask

    try:
        with dask.config.set(LOCAL_SCHEDULER_CONFIG):  # read when the scheduler starts
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=dashboard_address,
                env=dict(THREAD_ENV),
                silence_logs=logging.ERROR,
            )
    except (OSError, RuntimeError, TimeoutError) as exc:
        raise ClusterError(f"cannot start a Dask LocalCluster of {n} workers: {exc}") from None
    try:
        client = Client(cluster)
        try:
            client.register_plugin(_single_thread_plugin())
            yield client, _info(client, local=True)
        finally:
            client.close()
    finally:
        cluster.close()


@dataclass
class WarmUp:
    """What :func:`warm_up` did: its wall time and, per worker, the warm-up task's figures."""

    seconds: float = 0.0
    workers: dict[str, dict[str, Any]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)  # one line per worker that failed

    def to_json(self) -> dict[str, Any]:
        """JSON-ready figures."""
        return {
            "seconds": round(self.seconds, 3),
            "per_worker_s": {w: round(float(r["seconds"]), 3) for w, r in self.workers.items()},
            "kernels_compiled": max(
                (int(r.get("kernels_compiled", 0)) for r in self.workers.values()), default=0
            ),
            "problems": list(self.problems),
        }


def warm_up(client: Any, timeout_s: float = WARM_UP_TIMEOUT_S) -> WarmUp:
    """Run :func:`~.case.warm_worker` once on every worker now connected, all in parallel.

    Each is an ordinary task pinned to its worker (``workers=[address]``, no other worker
    allowed), so it runs in the worker's task thread like a case and the worker stays responsive.
    A worker that fails it (e.g. a cluster worker without the package) is a line in
    ``problems``, not an error: its cases will fail as rows with the reason. Workers that join
    later warm up in their first case.
    """
    t0 = time.perf_counter()
    out = WarmUp()
    token = uuid.uuid4().hex[:8]
    futures = {
        client.submit(
            warm_worker,
            key=f"warm-up-{i}-{token}",
            workers=[address],
            allow_other_workers=False,
            pure=False,
        ): address
        for i, address in enumerate(sorted(client.nthreads()))
    }
    if futures:
        from distributed import wait

        try:
            wait(list(futures), timeout=timeout_s)
        except TimeoutError:
            out.problems.append(f"warm-up not finished after {timeout_s:.0f} s")
        for fut, address in futures.items():
            if not fut.done():
                fut.cancel()
                continue
            try:
                res = fut.result()
            except Exception as exc:  # the task could not run on that worker
                out.problems.append(f"{address}: {type(exc).__name__}: {exc}".splitlines()[0])
                continue
            out.workers[address] = res
            if res.get("status") != "ok":
                out.problems.append(f"{address}: warm-up case {res['status']}: {res['error']}")
            fut.release()
    out.seconds = time.perf_counter() - t0
    return out


@dataclass(frozen=True)
class Task:
    """One Dask task: a readable key prefix, the function and its arguments, and its estimated
    relative cost (:func:`run_tasks` starts the costliest first)."""

    name: str
    func: Callable[..., Any]
    args: tuple[Any, ...]
    cost: float = 1.0


class _Running:
    """Names of tasks that reported "start" and have not finished (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._names: set[str] = set()

    def start(self, event: Any) -> None:
        _, msg = event
        if isinstance(msg, dict) and msg.get("state") == "start":
            with self._lock:
                self._names.add(str(msg.get("case_id")))

    def finish(self, name: str) -> None:
        with self._lock:
            self._names.discard(name)

    def __len__(self) -> int:
        with self._lock:
            return len(self._names)


def task_key(token: str, name: str) -> str:
    """The Dask key of a case task: ``drillstring_sim_case-<token>-<name>`` (see
    :data:`TASK_KEY_PREFIX`; the hex token ends Dask's group name, whatever the name)."""
    return f"{TASK_KEY_PREFIX}-{token}-{name}"


def task_name(key: str) -> str:
    """The task's name in a key made by :func:`task_key`."""
    return key.split("-", 2)[-1]


def run_tasks(
    client: Any,
    tasks: Sequence[Task],
    on_result: Callable[[str, Any], None],
    on_tick: Callable[[int], None] | None = None,
) -> None:
    """Submit every task and call ``on_result(name, value_or_exception)`` as each finishes.

    Tasks go to Dask costliest first (ties in the given order, with a matching ``priority``): the
    workers then end on short tasks and finish together. No more are in flight than the cluster
    has threads (counted again as each finishes, so workers that join are used): a worker holds
    only the task it runs, so a case that kills its worker takes no other case with it (Dask
    counts every task assigned to a dying worker as a suspect, and with few cases it assigns
    them ahead, two to a worker). Results
    are harvested with :class:`distributed.as_completed`, in the calling thread. A task that
    raised, or that Dask gave up on (``KilledWorker``: its worker died), passes the exception as
    the value; the loop goes on. ``on_tick(running)`` is called about every :data:`POLL_S`
    (from a helper thread) with the number of tasks that started (their ``start`` event, see
    :func:`~.case.run_case`) and have not finished. The task's name is its ``case_id`` event key;
    the Dask keys are :func:`task_key`.
    Ctrl-C cancels the tasks not yet finished and re-raises.
    """
    from distributed import as_completed

    names = [t.name for t in tasks]
    if len(set(names)) != len(names):
        raise ValueError("task names must be unique")
    if not tasks:
        return
    running = _Running()
    client.subscribe_topic(PROGRESS_TOPIC, running.start)
    token = uuid.uuid4().hex[:8]
    order = sorted(range(len(tasks)), key=lambda i: (-float(tasks[i].cost), i))
    waiting = collections.deque(enumerate(order))  # (rank, task index), costliest first
    pending: dict[Any, str] = {}
    done = as_completed()

    def capacity() -> int:
        return max(1, sum(client.nthreads().values()))

    def submit_more() -> None:
        room = capacity() - len(pending)
        while waiting and room > 0:
            rank, i = waiting.popleft()
            t = tasks[i]
            fut = client.submit(
                t.func,
                *t.args,
                key=task_key(token, t.name),
                pure=False,
                priority=len(order) - rank,
            )
            pending[fut] = t.name
            done.add(fut)
            room -= 1

    stop = threading.Event()
    ticker = None
    if on_tick is not None:

        def tick() -> None:
            while not stop.wait(POLL_S):
                on_tick(len(running))

        ticker = threading.Thread(target=tick, name="sweep-progress", daemon=True)
        ticker.start()
    try:
        submit_more()
        for fut in done:
            name = pending.pop(fut)
            try:
                value = fut.result()
            except Exception as exc:  # the task raised, or its worker died (KilledWorker)
                value = exc
            running.finish(name)
            fut.release()
            submit_more()  # before on_result: the workers are not kept waiting on it
            on_result(name, value)
    except BaseException:
        client.cancel(list(pending))
        raise
    finally:
        stop.set()
        if ticker is not None:
            ticker.join()
        with contextlib.suppress(Exception):
            client.unsubscribe_topic(PROGRESS_TOPIC)
