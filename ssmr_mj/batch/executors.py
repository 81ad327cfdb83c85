"""Batch backends, all ``concurrent.futures.Executor``: inline, local process pool, Ray.

| backend   | executor                                  | where the runs go                    |
|-----------|-------------------------------------------|--------------------------------------|
| inline    | ``InlineExecutor`` (runs in ``submit``)    | this process, one after another      |
| process   | ``ProcessPoolExecutor`` (forkserver)      | N local worker processes             |
| ray       | ``RayExecutor`` (``ObjectRef.future()``)   | a Ray cluster: local or ``address``  |

The process pool starts its workers from a forkserver that has already imported the project
(``set_forkserver_preload``), so a worker costs a fork, not a fresh interpreter, and no thread
of this process is ever forked. It has at most as many workers as runs, and each worker ends by
itself if this process dies (``ssmr_mj.batch.lifeline``). ``stop_executor`` ends a pool at once
(an interrupted batch): queued runs are cancelled and the workers in flight terminated.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import importlib.util
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from ssmr_mj.batch.lifeline import ProcessRef, guard_worker
from ssmr_mj.batch.signals import TERMINATION_SIGNALS
from ssmr_mj.errors import ConfigError

BACKENDS = ("inline", "process", "ray")
"""Backend names ``make_executor`` accepts."""

PRELOAD_MODULES = [
    "ssmr_mj.batch.worker",
    "ssmr_mj.log.scenario",
    "ssmr_mj.plants.mujoco",
    "ssmr_mj.controllers.coordinated_arc",
    "numpy.ma",  # imported lazily by np.unique in a log's terrain message: ~60 ms every worker
]
"""Imported once by the forkserver, so each forked worker starts warm."""

WORKERS_PER_CPU = 4
"""``--workers`` may be at most this many per CPU of the machine (``max_workers``)."""

STOP_GRACE_S = 5.0
"""Seconds a terminated pool worker gets to exit before it is killed."""


class InlineExecutor(concurrent.futures.Executor):
    """Runs every submitted call at once, in this process (the serial backend)."""

    def submit(
        self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any
    ) -> concurrent.futures.Future:
        """Runs ``fn(*args, **kwargs)`` now and returns its finished future."""
        future: concurrent.futures.Future = concurrent.futures.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # noqa: BLE001 - delivered through the future
            if isinstance(error, KeyboardInterrupt | SystemExit):
                raise
            future.set_exception(error)
        return future


@contextlib.contextmanager
def _signal_handlers_kept() -> Iterator[None]:
    """Puts the termination signals' Python handlers back after the block (``ray.init``).

    ``ray.init`` installs its own SIGTERM handler (``sys.exit(SIGTERM)``, and abseil's
    failure handler below it), which would end an interrupted batch with status 15 and its
    manifest still "running" instead of ``termination_signals``' clean stop.
    """
    main = threading.current_thread() is threading.main_thread()
    kept = {s: signal.getsignal(s) for s in TERMINATION_SIGNALS} if main else {}
    try:
        yield
    finally:
        for signum, handler in kept.items():
            if handler is not None:  # None: set from C before us, which Python cannot restore
                signal.signal(signum, handler)


class RayExecutor(concurrent.futures.Executor):
    """A ``concurrent.futures.Executor`` over Ray tasks (one CPU each, no retries).

    Ray (2.x) has no Executor of its own; ``ObjectRef.future()`` gives a
    ``concurrent.futures.Future``, which is all ``submit`` needs.

    Args:
        address: a running cluster (``host:port`` of ``ray start --head``, ``auto``, or
            ``ray://host:10001``); None starts a local cluster for this process.
        workers: CPUs of the local cluster (ignored with ``address``).
    """

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise ConfigError(
                "--backend ray: Ray is not installed; pip install 'ssmr-mj[ray]'"
            ) from None
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        self._ray = ray
        self._owns = not ray.is_initialized()
        if self._owns:
            options: dict[str, Any] = {"log_to_driver": False, "configure_logging": False}
            if address is None:
                options.update(num_cpus=workers, include_dashboard=False)
            with _signal_handlers_kept():
                try:
                    ray.init(address=address, **options)
                except (ConnectionError, RuntimeError, ValueError) as error:
                    message = f"--address {address}: cannot connect to Ray ({error})"
                    raise ConfigError(message) from None
        self._remote: dict[Callable[..., Any], Any] = {}
        self._refs: list[Any] = []
        self._workers = workers

    @property
    def capacity(self) -> int:
        """Returns how many tasks run at once: the cluster's CPUs (one per task)."""
        cpus = self._ray.cluster_resources().get("CPU")
        return max(1, int(cpus)) if cpus else max(1, self._workers or 1)

    def submit(
        self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any
    ) -> concurrent.futures.Future:
        """Submits ``fn(*args, **kwargs)`` as a Ray task; returns its future."""
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._ray.remote(num_cpus=1, max_retries=0)(fn)
            self._remote[fn] = remote
        ref = remote.remote(*args, **kwargs)
        self._refs.append(ref)
        future = ref.future()
        # Forget finished tasks: the driver never holds more refs than tasks in flight.
        future.add_done_callback(lambda _, ref=ref: self._forget(ref))
        return future

    def _forget(self, ref: Any) -> None:
        with contextlib.suppress(ValueError):  # already cleared by shutdown()
            self._refs.remove(ref)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Disconnects (and stops the cluster if this executor started it).

        With ``cancel_futures`` the tasks not finished yet are cancelled first (force: their
        worker processes are killed), so an interrupted batch stops using a shared cluster.
        """
        if cancel_futures and self._ray.is_initialized():
            for ref in self._refs:
                with contextlib.suppress(Exception):  # finished or already gone: fine
                    self._ray.cancel(ref, force=True)
        self._refs.clear()
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()


def default_workers() -> int:
    """Returns the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def max_workers() -> int:
    """Returns the largest ``--workers``: ``WORKERS_PER_CPU`` per CPU of this machine."""
    return WORKERS_PER_CPU * max(1, os.cpu_count() or 1)


def check_backend(backend: str, workers: int | None, address: str | None) -> int:
    """Checks the backend settings before anything runs; returns the worker count to use.

    Args:
        backend: inline, process or ray.
        workers: requested workers (None: ``default_workers``), 1..``max_workers``.
        address: Ray cluster address (ray only).

    Raises:
        ConfigError: unknown backend, worker count out of range, ``address`` without ray, Ray
            not installed.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"--backend: must be one of {', '.join(BACKENDS)}, got {backend!r}")
    limit = max_workers()
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= limit
    ):
        raise ConfigError(
            f"--workers: must be an integer in 1..{limit} ({WORKERS_PER_CPU} per CPU of this "
            f"machine), got {workers!r}"
        )
    if address is not None and backend != "ray":
        raise ConfigError("--address: only with --backend ray")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError("--backend ray: Ray is not installed; pip install 'ssmr-mj[ray]'")
    return workers or default_workers()


def pool_size(backend: str, workers: int, runs: int) -> int:
    """Returns how many runs go at once: a process pool never has more workers than runs."""
    if backend == "inline" or (backend == "process" and workers == 1):
        return 1
    if backend == "process":
        return max(1, min(workers, runs))
    return workers


def process_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """Returns a process pool whose workers end by themselves if this process dies."""
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=process_context(),
        initializer=guard_worker,
        initargs=(ProcessRef.of(os.getpid()),),
    )


def stop_executor(executor: concurrent.futures.Executor) -> None:
    """Stops ``executor`` now: cancels what has not started and ends the runs in flight.

    A process pool's workers are terminated (SIGTERM; SIGKILL after ``STOP_GRACE_S``), so no
    process of the pool outlives an interrupted batch. Calling it twice is harmless.
    """
    if not isinstance(executor, concurrent.futures.ProcessPoolExecutor):
        executor.shutdown(wait=False, cancel_futures=True)
        return
    # Python 3.11 has no public way to end a pool's busy workers (3.14 adds
    # terminate_workers()); _processes is the pid -> Process map the pool keeps.
    processes = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(OSError, ValueError):
            process.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for process in processes:
        with contextlib.suppress(OSError, ValueError):
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(1.0)
    # The pool's manager thread sees its workers gone, fails the futures left and exits.
    executor.shutdown(wait=True)


@contextlib.contextmanager
def make_executor(
    backend: str,
    *,
    workers: int | None = None,
    address: str | None = None,
    runs: int | None = None,
) -> Iterator[concurrent.futures.Executor]:
    """Yields the executor of ``backend``; shuts it down afterwards (stops it on an error).

    Args:
        backend: inline, process or ray. ``process`` with one worker runs inline.
        workers: worker processes (process) or local-cluster CPUs (ray); None: the CPUs here.
        address: Ray cluster address (ray only).
        runs: number of runs to come (a process pool gets no more workers than that).

    Raises:
        ConfigError: unknown backend, bad worker count, Ray missing or unreachable.
    """
    n = check_backend(backend, workers, address)
    size = pool_size(backend, n, n if runs is None else runs)
    if backend == "ray":
        executor: concurrent.futures.Executor = RayExecutor(address, workers)
    elif backend == "inline" or n == 1:
        executor = InlineExecutor()
    else:
        executor = process_pool(size)
    try:
        yield executor
    except BaseException:
        stop_executor(executor)
        raise
    else:
        executor.shutdown(wait=True)


def warm_up_process_pool() -> None:
    """Starts the forkserver now (it imports ``PRELOAD_MODULES`` while the batch expands)."""
    if process_context().get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def process_context() -> multiprocessing.context.BaseContext:
    """Returns the start method of the process pool: a preloaded forkserver, else spawn."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD_MODULES)
        return context
    return multiprocessing.get_context("spawn")
