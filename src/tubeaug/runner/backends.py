"""Execution backends of the job grid (:mod:`tubeaug.runner.grid`): the same job function
on a process pool or on Ray.

Contract (:class:`Backend`): a context manager whose ``imap_unordered(fn, tasks)`` yields
``(task, fn(task))`` as tasks finish, or ``(task, exception)`` when the worker running it died
(the job function itself records its own errors and does not raise).

- ``local``: a ``spawn`` process pool of ``workers`` processes (default: all cores), one torch
  and OpenMP thread each; workers die with the sweep (Linux parent-death signal), so a killed
  sweep leaves no job running behind it.
- ``ray``: Ray tasks reserving ``cpus_per_task`` CPUs and ``gpus_per_task`` GPUs each, on a local
  Ray started here (``workers`` CPUs) or on an existing cluster by address. The address is
  checked with a plain TCP connection first: ``ray.init`` waits for minutes on an address that
  does not answer. A cluster with token authentication (current Ray's default) needs its token
  here too, read by Ray itself: ``~/.ray/auth_token``, the file ``RAY_AUTH_TOKEN_PATH`` names,
  or ``RAY_AUTH_TOKEN``; a refusal for want of it says so (:data:`AUTH_HINT`). A task whose
  worker process or node dies is retried by Ray (up to ``max_retries`` times, on any node that
  has the resources); exceptions raised by the job function are not retried. The job function
  must therefore be safe to run again: the sweep's jobs resume from what their killed attempt
  finished.
"""

from __future__ import annotations

import logging
import os
import socket
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from types import TracebackType
from typing import Any, Protocol, TypeVar

from tubeaug.errors import ConfigError

T = TypeVar("T")
THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
ADDRESS_TIMEOUT_S = 3.0
# what to do when a cluster refuses this process for want of its token (Ray's own message says
# where Ray looks; this one says how to hand the token to a sweep)
AUTH_HINT = ("the cluster uses token authentication: copy the token that `ray get-auth-token` "
             "prints on the head node to ~/.ray/auth_token here, or run this command with "
             "RAY_AUTH_TOKEN_PATH=FILE (a file holding it, readable by you only) or "
             "RAY_AUTH_TOKEN=TOKEN; every node needs the same token")


class Backend(Protocol):
    """Runs a picklable, importable function over tasks."""

    def __enter__(self) -> Backend: ...

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None: ...

    def imap_unordered(self, fn: Callable[[T], Any], tasks: Sequence[T]
                       ) -> Iterator[tuple[T, Any]]: ...


def _init_worker(parent_pid: int) -> None:
    """One thread per worker; the worker gets SIGKILL when the sweep process dies (and exits
    at once if the sweep died while this worker was still starting)."""
    for name in THREAD_ENV:
        os.environ[name] = "1"
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except OSError:  # pragma: no cover - no glibc
            pass
    if os.getppid() != parent_pid:  # the signal only covers deaths after the prctl call
        os._exit(1)
    import torch

    torch.set_num_threads(1)


class LocalBackend:
    """A ``spawn`` process pool on this machine.

    Args:
        workers: worker processes (jobs at once).
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalBackend:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=et is None, cancel_futures=True)
            self._pool = None

    def imap_unordered(self, fn: Callable[[T], Any], tasks: Sequence[T]
                       ) -> Iterator[tuple[T, Any]]:
        saved = {k: os.environ.get(k) for k in THREAD_ENV}
        os.environ.update({k: "1" for k in THREAD_ENV})  # inherited by the spawned workers
        try:
            self._pool = ProcessPoolExecutor(max_workers=max(1, min(self.workers, len(tasks))),
                                             mp_context=get_context("spawn"),
                                             initializer=_init_worker,
                                             initargs=(os.getpid(),))
            futures = {self._pool.submit(fn, t): t for t in tasks}
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    yield futures[fut], fut.result()
                except Exception as err:  # noqa: BLE001 - a dead worker: reported per task
                    yield futures[fut], err


def check_ray_address(address: str, timeout_s: float = ADDRESS_TIMEOUT_S) -> None:
    """ConfigError unless something accepts TCP connections at ``address`` within
    ``timeout_s`` (tried as given and as Ray resolves it: Ray maps loopback to the node IP)."""
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ConfigError("ray_address", f"{address!r} is not host:port or ray://host:port")
    candidates = [(host.strip("[]"), int(port))]
    try:
        from ray._private.services import resolve_ip_for_localhost

        resolved = resolve_ip_for_localhost(host)
        if resolved != host:
            candidates.append((resolved, int(port)))
    except Exception:  # noqa: BLE001 - private helper; the address as given is enough
        pass
    errors = []
    for h, p in candidates:
        try:
            with socket.create_connection((h, p), timeout=timeout_s):
                return
        except OSError as err:
            errors.append(f"{h}:{p}: {err.strerror or err}")
    raise ConfigError("ray_address", f"no Ray cluster answers at {address!r} "
                      f"({'; '.join(errors)}); start one with `ray start --head` and pass the "
                      "address it prints, or leave --ray-address out to start a local Ray")


class RayBackend:
    """Ray tasks, each reserving ``cpus_per_task`` CPUs and ``gpus_per_task`` GPUs.

    Args:
        address: an existing cluster, or None to start a local Ray with ``workers`` CPUs.
        workers: CPUs of the local Ray (ignored with an address).
        cpus_per_task: CPUs per task.
        gpus_per_task: GPUs per task (0: none).
        max_retries: reruns of a task whose worker process or node died (system failures
            only: an exception raised by ``fn`` is its result, never retried).
    """

    def __init__(self, address: str | None, workers: int, cpus_per_task: float,
                 gpus_per_task: float, max_retries: int = 3) -> None:
        self.address, self.workers = address, workers
        self.cpus_per_task, self.gpus_per_task = cpus_per_task, gpus_per_task
        self.max_retries = max_retries

    def __enter__(self) -> RayBackend:
        try:
            import ray
        except ImportError as err:
            raise ConfigError("backend", "ray is not installed; pip install 'tubeaug[ray]'"
                              ) from err
        env = {"env_vars": {k: "1" for k in THREAD_ENV}}
        if self.address is not None:
            check_ray_address(self.address)
            try:
                ray.init(address=self.address, runtime_env=env, logging_level=logging.WARNING)
            except Exception as err:  # noqa: BLE001 - connection, authentication, version
                hint = f"; {AUTH_HINT}" if type(err).__name__ == "AuthenticationError" else ""
                raise ConfigError("ray_address", f"cannot join the Ray cluster at "
                                                 f"{self.address!r}: {type(err).__name__}: "
                                                 f"{err}{hint}") from err
        else:
            try:
                ray.init(num_cpus=self.workers, include_dashboard=False, runtime_env=env,
                         logging_level=logging.WARNING)
            except Exception as err:  # noqa: BLE001
                raise ConfigError("backend", f"cannot start a local Ray: "
                                             f"{type(err).__name__}: {err}") from err
        have = ray.cluster_resources()
        for name, need in (("CPU", self.cpus_per_task), ("GPU", self.gpus_per_task)):
            if need > 0 and have.get(name, 0.0) < need:
                ray.shutdown()
                raise ConfigError(f"{name.lower()}s_per_task",
                                  f"each task asks for {need} {name}, the cluster has "
                                  f"{have.get(name, 0.0)}; tasks would wait forever")
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        import ray

        ray.shutdown()

    def imap_unordered(self, fn: Callable[[T], Any], tasks: Sequence[T]
                       ) -> Iterator[tuple[T, Any]]:
        import ray

        remote = ray.remote(num_cpus=self.cpus_per_task, num_gpus=self.gpus_per_task,
                            max_retries=self.max_retries, retry_exceptions=False)(fn)
        refs = {remote.remote(t): t for t in tasks}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            task = refs.pop(done[0])
            try:
                yield task, ray.get(done[0])
            except Exception as err:  # noqa: BLE001 - died on every try: reported per task
                yield task, err
