"""Where evaluations run: in this process, in a local process pool, or on a Ray cluster.

Every executor has `map(fn, args_list)`, which calls `fn(*args)` for each entry and yields
`(index, result)` as results complete (not in order), so the learner logs each evaluation
as soon as it finishes. `fn` and its arguments are pickled; workers build their own Drake
objects. Use an executor as a context manager (or call `start()`/`close()`): start-up of
the pool or cluster happens in `start()`, once, not in `map`.
"""

import abc
import concurrent.futures
import logging
import multiprocessing
import os
import signal
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol


class Executor(Protocol):
    workers: int

    def start(self) -> None: ...

    def close(self) -> None: ...

    def terminate(self) -> None: ...

    def map(self, fn: Callable, args_list: Sequence[tuple]) -> Iterator[tuple[int, Any]]: ...


def DefaultWorkers() -> int:
    """One worker per core this process may use."""
    return len(os.sched_getaffinity(0))


class _StartedInWith(abc.ABC):
    """`with executor:` calls start() on entry and close() on exit."""

    def __enter__(self):
        self.start()
        return self

    @abc.abstractmethod
    def start(self) -> None: ...

    @abc.abstractmethod
    def close(self) -> None: ...

    def __exit__(self, exc_type, exc, traceback):
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            self.terminate()  # Ctrl-C: do not wait for the evaluations still running
        else:
            self.close()
        return False

    def terminate(self) -> None:
        """Stops at once (Ctrl-C): by default the same as close()."""
        self.close()


class SerialExecutor(_StartedInWith):
    """Runs every evaluation in this process, in order (debugging, and the reference)."""

    workers = 1

    def start(self) -> None:
        pass

    def close(self) -> None:
        pass

    def map(self, fn: Callable, args_list: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        for index, args in enumerate(args_list):
            yield index, fn(*args)


def MakeExecutor(kind: str = "process", workers: int | None = None, address: str | None = None):
    """An executor by name, for command lines: 'serial', 'process' (default) or 'ray'
    (`address` joins an existing Ray cluster)."""
    if kind == "serial":
        return SerialExecutor()
    if kind == "process":
        return ProcessExecutor(workers)
    if kind == "ray":
        return RayExecutor(workers, address)
    from drake_insert.common.validation import ScenarioError

    raise ScenarioError(f"executor: '{kind}' is not an executor (allowed: serial, process, ray)")


def _Ready() -> int:
    return os.getpid()


def _IgnoreSigint() -> None:
    """Worker initializer: Ctrl-C reaches the whole process group, and only the parent
    handles it (it stops the workers); a worker would print a traceback of its own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class ProcessExecutor(_StartedInWith):
    """A local pool of `workers` processes (default: one per core), started with 'spawn'
    (or 'forkserver'): Drake objects do not survive a fork, so each worker starts clean."""

    def __init__(self, workers: int | None = None, context: str = "spawn"):
        if context not in ("spawn", "forkserver"):
            raise ValueError(f"context: '{context}' is not allowed; expected spawn or forkserver")
        self.workers = workers or DefaultWorkers()
        self._context = context
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None

    def start(self) -> None:
        """Starts the worker processes and waits until each has answered once."""
        if self._pool is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context(self._context), initializer=_IgnoreSigint
            )
            concurrent.futures.wait([self._pool.submit(_Ready) for _ in range(self.workers)])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Ends the workers now (SIGTERM), dropping the evaluations still running."""
        if self._pool is not None:
            processes = list((getattr(self._pool, "_processes", None) or {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            for process in processes:
                process.join(timeout=10)
            self._pool = None

    def map(self, fn: Callable, args_list: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        self.start()
        assert self._pool is not None  # start() made it
        futures = {self._pool.submit(fn, *args): index for index, args in enumerate(args_list)}
        try:
            for future in concurrent.futures.as_completed(futures):
                yield futures[future], future.result()
        finally:
            for future in futures:
                future.cancel()


def _Apply(fn: Callable, *args) -> Any:
    return fn(*args)


class RayExecutor(_StartedInWith):
    """Runs each evaluation as a Ray task. With `address=None` it starts a local cluster
    with `workers` CPUs (default: one per core), no dashboard, and every server on
    loopback; with `address` ("ray://..." or "host:port", or "auto") it joins an existing
    cluster and uses all of its CPUs. `close()` shuts Ray down (or disconnects)."""

    def __init__(self, workers: int | None = None, address: str | None = None):
        self.workers = workers or (DefaultWorkers() if address is None else 0)
        self._address = address
        self._ray: Any = None  # the ray module, once started
        self._remote: Any = None

    def start(self) -> None:
        """Starts (or joins) the cluster and waits until `workers` tasks ran once."""
        if self._ray is not None:
            return
        if self._address is None:
            # Ray binds its servers to the node's IP on every interface unless the node IP
            # is loopback, and it only picks loopback when clusters are switched off (read
            # once, when ray is first imported).
            os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        try:
            import ray
        except ImportError:
            raise ImportError("RayExecutor needs the 'ray' package: pip install ray") from None
        if self._address is None:
            ray.init(num_cpus=self.workers, include_dashboard=False, logging_level=logging.WARNING)
            node_ip = ray.util.get_node_ip_address()
            if node_ip not in ("127.0.0.1", "::1"):
                warnings.warn(
                    f"Ray's local cluster listens on {node_ip}, not loopback (ray was imported before RayExecutor?)", stacklevel=2
                )
        else:
            ray.init(address=self._address, logging_level=logging.WARNING)
            if not self.workers:
                self.workers = int(ray.cluster_resources().get("CPU", 1))
        self._ray = ray
        self._remote = ray.remote(num_cpus=1)(_Apply)
        ready = ray.remote(num_cpus=1)(_Ready)
        ray.get([ready.remote() for _ in range(self.workers)])

    def close(self) -> None:
        if self._ray is not None:
            self._ray.shutdown()
            self._ray = None
            self._remote = None

    def map(self, fn: Callable, args_list: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        self.start()
        ray = self._ray
        fn_ref = ray.put(fn)
        refs = {self._remote.remote(fn_ref, *args): index for index, args in enumerate(args_list)}
        pending = list(refs)
        cancel = True
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield refs[done[0]], ray.get(done[0])
        except BaseException:  # Ctrl-C, or the caller stopped early (GeneratorExit)
            # A local cluster's workers end with it (close() shuts it down), and cancelling
            # tasks while they complete races Ray's task manager into a fatal check
            # (ray-project/ray#54798, seen on Ctrl-C): only a joined cluster's are cancelled.
            cancel = self._address is not None
            raise
        finally:
            for ref in pending if cancel else ():
                ray.cancel(ref)
