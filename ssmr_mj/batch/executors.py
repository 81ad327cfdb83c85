"""Batch backends, all ``concurrent.futures.Executor``: inline, local process pool, Ray.

| backend   | executor                                  | where the runs go                    |
|-----------|-------------------------------------------|--------------------------------------|
| inline    | ``InlineExecutor`` (runs in ``submit``)    | this process, one after another      |
| process   | ``ProcessPoolExecutor`` (forkserver)      | N local worker processes             |
| ray       | ``RayExecutor`` (``ObjectRef.future()``)   | a Ray cluster: local or ``address``  |

The process pool starts its workers from a forkserver that has already imported the project
(``set_forkserver_preload``), so a worker costs a fork, not a fresh interpreter, and no thread
of this process is ever forked.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterator
from typing import Any

from ssmr_mj.errors import ConfigError

BACKENDS = ("inline", "process", "ray")
"""Backend names ``make_executor`` accepts."""

PRELOAD_MODULES = [
    "ssmr_mj.batch.worker",
    "ssmr_mj.scenario_logging",
    "ssmr_mj.sim",
    "ssmr_mj.controllers.coordinated_arc",
]
"""Imported once by the forkserver, so each forked worker starts warm."""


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
            try:
                ray.init(address=address, **options)
            except (ConnectionError, RuntimeError, ValueError) as error:
                raise ConfigError(f"--address {address}: cannot connect to Ray ({error})") from None
        self._remote: dict[Callable[..., Any], Any] = {}

    def submit(
        self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any
    ) -> concurrent.futures.Future:
        """Submits ``fn(*args, **kwargs)`` as a Ray task; returns its future."""
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._ray.remote(num_cpus=1, max_retries=0)(fn)
            self._remote[fn] = remote
        return remote.remote(*args, **kwargs).future()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Disconnects (and stops the cluster if this executor started it)."""
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()


def default_workers() -> int:
    """Returns the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def make_executor(
    backend: str, *, workers: int | None = None, address: str | None = None
) -> Iterator[concurrent.futures.Executor]:
    """Yields the executor of ``backend`` and shuts it down afterwards.

    Args:
        backend: inline, process or ray. ``process`` with one worker runs inline.
        workers: worker processes (process) or local-cluster CPUs (ray); None: the CPUs here.
        address: Ray cluster address (ray only).

    Raises:
        ConfigError: unknown backend, bad worker count, Ray missing or unreachable.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"--backend: must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {workers}")
    if address is not None and backend != "ray":
        raise ConfigError("--address: only with --backend ray")
    if backend == "ray":
        executor: concurrent.futures.Executor = RayExecutor(address, workers)
    elif backend == "inline" or (workers or default_workers()) == 1:
        executor = InlineExecutor()
    else:
        context = process_context()
        executor = concurrent.futures.ProcessPoolExecutor(
            max_workers=workers or default_workers(), mp_context=context
        )
    try:
        yield executor
    except BaseException:
        executor.shutdown(wait=False, cancel_futures=True)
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
