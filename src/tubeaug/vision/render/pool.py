"""A pool of renderer processes, each with its own EGL context, for throughput on several cores.

The parent builds the World once and hands it to each worker at start (spawn start method, so no GL
state is ever forked). A call to :meth:`RendererPool.render` cuts the poses into contiguous chunks,
sends each chunk's poses through the worker's pipe, and the worker draws them into its own
shared-memory image buffer; the parent copies each chunk back in order, so results are in the order
of the poses and identical to a single :class:`~tubeaug.vision.render.renderer.Renderer`'s. As with
any spawn-started pool, a script that creates one must guard its entry point with
``if __name__ == "__main__":``.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import weakref
from multiprocessing import shared_memory
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Literal, Unpack

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.base import StateRendering, check_poses
from tubeaug.vision.render.renderer import EGLUnavailableError, Renderer, RendererOptions
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import World, WorldConfig

#: A worker's error as plain strings: (exception type name, field, reason).
_Packed = tuple[str, str, str]
#: A worker's reply: ("ready", its GL renderer) once started, ("done", views drawn) per chunk, or
#: ("error", the packed exception).
_Reply = (tuple[Literal["ready"], str] | tuple[Literal["done"], int]
          | tuple[Literal["error"], _Packed])


def _pack(e: BaseException) -> _Packed:
    """An exception as plain strings (ConfigError's two-argument constructor does not pickle)."""
    if isinstance(e, ConfigError):
        return type(e).__name__, e.field, e.reason
    return type(e).__name__, "renderer.worker", f"{type(e).__name__}: {e}"


def _unpack(packed: _Packed) -> ConfigError:
    name, field, reason = packed
    cls = EGLUnavailableError if name == EGLUnavailableError.__name__ else ConfigError
    return cls(field, reason)


def _worker(conn: Connection, world: World, camera: CameraConfig, shm_name: str,
            capacity: int, threads: int | None, options: RendererOptions) -> None:
    """Worker loop: receive (poses) or None; render into shared memory; reply the count."""
    if threads is not None:
        os.environ["LP_NUM_THREADS"] = str(threads)  # llvmpipe's rasteriser threads
    shm = None
    try:
        renderer = Renderer(world, camera, max_batch=capacity, **options)
        shm = shared_memory.SharedMemory(name=shm_name)
        images = np.ndarray((capacity, camera.height, camera.width), np.uint8, buffer=shm.buf)
        conn.send(("ready", renderer.gl_renderer))
    except BaseException as e:  # report any start-up failure to the parent, then stop
        conn.send(("error", _pack(e)))
        return
    try:
        while True:
            poses = conn.recv()
            if poses is None:
                break
            try:
                images[: len(poses)] = renderer.render(poses)
                conn.send(("done", len(poses)))
            except Exception as e:
                conn.send(("error", _pack(e)))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        renderer.close()
        del images
        shm.close()


def _shutdown(procs: list[BaseProcess], conns: list[Connection],
              shms: list[shared_memory.SharedMemory], views: list[np.ndarray]) -> None:
    views.clear()  # release the arrays on the shared memory before closing it
    for c in conns:
        try:
            c.send(None)
        except (OSError, ValueError):
            pass
    for p in procs:
        p.join(timeout=5)
        if p.is_alive():
            p.terminate()
            p.join(timeout=5)
    for c in conns:
        c.close()
    for s in shms:
        s.close()
        s.unlink()


class RendererPool(StateRendering):
    """Renders views in ``workers`` processes; the same contract as a Renderer.

    Args:
        world: a WorldConfig or a prebuilt World (built once here, sent to every worker).
        camera: intrinsics, resolution and mounting.
        workers: number of processes (each with its own EGL context).
        chunk: most views a worker draws per message (and its shared-memory capacity).
        threads_per_worker: llvmpipe rasteriser threads per worker (LP_NUM_THREADS; ignored by
            GPU drivers); 1 (default) keeps one core per worker busy with a worker's main thread
            plus one rasteriser; None keeps Mesa's default (one per core).
        renderer_options: keyword arguments of every worker's Renderer (device_index, layout,
            anisotropy, cull_cell_m, cull_min_triangles).

    Raises:
        ConfigError: bad arguments, or a worker failed to start (e.g. no EGL device: the
            worker's EGLUnavailableError is raised here); other worker errors are raised as
            ConfigError for ``renderer.worker`` with the original type and message.
    """

    def __init__(self, world: WorldConfig | World | None = None,
                 camera: CameraConfig | None = None, workers: int = 2, *, chunk: int = 1024,
                 threads_per_worker: int | None = 1,
                 **renderer_options: Unpack[RendererOptions]) -> None:
        require(isinstance(workers, int) and workers > 0, "renderer.workers",
                f"must be a positive integer, got {workers!r}")
        require(chunk > 0, "renderer.chunk", f"must be positive, got {chunk}")
        require(threads_per_worker is None or threads_per_worker > 0,
                "renderer.threads_per_worker", "must be positive or None")
        built = world if isinstance(world, World) else build_world(world or WorldConfig())
        self.camera = camera if camera is not None else CameraConfig()
        self.workers = workers
        self.chunk = chunk
        shape = (chunk, self.camera.height, self.camera.width)
        ctx = mp.get_context("spawn")
        self._procs: list[BaseProcess] = []
        self._conns: list[Connection] = []
        self._shms: list[shared_memory.SharedMemory] = []
        self._views: list[np.ndarray] = []
        self._finalizer = weakref.finalize(self, _shutdown, self._procs, self._conns, self._shms,
                                           self._views)
        for _ in range(workers):
            shm = shared_memory.SharedMemory(create=True, size=int(np.prod(shape)))
            self._shms.append(shm)
            self._views.append(np.ndarray(shape, np.uint8, buffer=shm.buf))
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, daemon=True,
                               args=(child, built, self.camera, shm.name, chunk,
                                     threads_per_worker, RendererOptions(**renderer_options)))
            proc.start()
            child.close()
            self._procs.append(proc)
            self._conns.append(parent)
        self.gl_renderer = ""
        for conn in self._conns:
            reply = self._receive(conn)
            if reply[0] == "error":
                self.close()
                raise _unpack(reply[1])
            assert reply[0] == "ready"  # a worker's first reply
            self.gl_renderer = reply[1]

    def _receive(self, conn: Connection) -> _Reply:
        try:
            return conn.recv()
        except EOFError:
            self.close()
            raise ConfigError("renderer.workers", "a render worker died unexpectedly") from None

    def __enter__(self) -> RendererPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers and free their shared memory."""
        self._finalizer()

    def render(self, poses: np.ndarray) -> np.ndarray:
        """Images (B, H, W) uint8 of camera poses T_IC (B, 4, 4), in the order of the poses."""
        poses = check_poses(poses)
        require(self._finalizer.alive, "renderer", "is closed")
        b = len(poses)
        out = np.empty((b, self.camera.height, self.camera.width), np.uint8)
        size = min(self.chunk, max(1, -(-b // self.workers)))
        starts = list(range(0, b, size))
        pending: list[tuple[int, int, int]] = []  # (worker, start, stop) in submission order
        free = list(range(self.workers))
        k = 0
        while k < len(starts) or pending:
            while free and k < len(starts):
                w = free.pop(0)
                s = starts[k]
                self._conns[w].send(poses[s:s + size])
                pending.append((w, s, min(s + size, b)))
                k += 1
            w, s, e = pending.pop(0)
            reply = self._receive(self._conns[w])
            if reply[0] == "error":
                for w2, _, _ in pending:  # drain the others so the pipes stay in step
                    self._receive(self._conns[w2])
                raise _unpack(reply[1])
            out[s:e] = self._views[w][: e - s]
            free.append(w)
        return out
