"""Executors: where a campaign's runs execute. Both yield (run index, row or None, error or None)
as runs finish, so the caller writes each result at once.

LocalPool: one single-worker ``concurrent.futures.ProcessPoolExecutor`` per core. A worker that
dies breaks only its own executor, so the run it held is known exactly: it is recorded as an
error and that slot gets a new worker; the other slots keep running.

RayPool: Ray tasks (Ray from PyPI, the ``cluster`` extra): a local cluster started for the
campaign, or an existing one joined at HOST:PORT. A task whose worker or node dies fails alone.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import socket

from ..errors import InputError

_PRELOAD = ["wbosc.campaign.worker", "wbosc.experiments"]


def _describe_exit(code) -> str:
    if code is None:
        return "it stopped answering"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class LocalPool:
    name = "local"

    def __init__(self, jobs: int):
        if jobs < 1:
            raise InputError(f"--jobs must be at least 1, got {jobs}")
        self.jobs = jobs
        # forkserver: workers are forks of one clean, single-threaded server that has imported wbosc
        self.ctx = multiprocessing.get_context("forkserver")
        self.ctx.set_forkserver_preload(_PRELOAD)
        self.slots: list[cf.ProcessPoolExecutor | None] = [self._executor() for _ in range(jobs)]
        # start every worker now (the server imports wbosc once; each worker is a fork of it) and
        # warm it (the model files parsed), so the campaign's first runs pay no start-up
        from .worker import warm

        cf.wait([ex.submit(warm) for ex in self.slots])

    def _executor(self) -> cf.ProcessPoolExecutor:
        from .worker import init_worker

        return cf.ProcessPoolExecutor(max_workers=1, mp_context=self.ctx, initializer=init_worker,
                                      initargs=(os.getpid(),))

    @staticmethod
    def _process(ex):
        procs = list(getattr(ex, "_processes", {}).values())
        return procs[0] if procs else None

    def run(self, fn, args_of, indices):
        pending = list(indices)[::-1]
        running: dict = {}  # future -> (slot, index, process)
        free = list(range(self.jobs))[::-1]
        try:
            while pending or running:
                while free and pending:
                    slot, index = free.pop(), pending.pop()
                    if self.slots[slot] is None:
                        self.slots[slot] = self._executor()
                    fut = self.slots[slot].submit(fn, *args_of(index))
                    running[fut] = (slot, index, self._process(self.slots[slot]))
                done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    slot, index, proc = running.pop(fut)
                    if fut.exception() is None and pending:
                        # the slot's next run starts before this result is written: no idle worker
                        nxt = pending.pop()
                        running[self.slots[slot].submit(fn, *args_of(nxt))] = (slot, nxt, proc)
                    else:
                        free.append(slot)
                    try:
                        yield index, fut.result(), None
                    except cf.process.BrokenProcessPool:
                        code = None
                        if proc is not None:
                            proc.join(timeout=5)
                            code = proc.exitcode
                        self._discard(slot)
                        yield index, None, f"the worker process died ({_describe_exit(code)})"
                    except Exception as e:  # the worker could not run the task at all (e.g. pickling)
                        yield index, None, f"{type(e).__name__}: {e}"
        finally:
            self.close()

    def _discard(self, slot: int) -> None:
        ex = self.slots[slot]
        self.slots[slot] = None
        if ex is not None:
            for p in list(getattr(ex, "_processes", {}).values()):
                if p.is_alive():
                    p.kill()
            ex.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        for slot in range(self.jobs):
            self._discard(slot)


def check_address(address: str, timeout: float = 3.0) -> tuple[str, int]:
    """HOST:PORT of a Ray cluster that answers, else an InputError naming it."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"--ray: '{address}' is not HOST:PORT")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as e:
        raise InputError(f"--ray: no Ray cluster answers at {address} ({e.strerror or e})") from None
    return host, int(port)


def import_ray():
    try:
        import ray
    except ImportError:
        raise InputError("--ray needs Ray: pip install 'wbosc[cluster]'") from None
    return ray


class RayPool:
    name = "ray"

    def __init__(self, address: str | None, jobs: int | None):
        if address:
            check_address(address)
        ray = import_ray()
        self.ray = ray
        self.started_here = False
        # Ray's own logs stay in its session folder; the campaign prints only its progress
        kwargs = dict(log_to_driver=False, logging_level="ERROR", configure_logging=True,
                      include_dashboard=False)
        if not ray.is_initialized():
            if address:
                # clusters started with `ray start` use token authentication (Ray >= 2.60)
                os.environ.setdefault("RAY_AUTH_MODE", "token")
                try:
                    ray.init(address=address, **{k: v for k, v in kwargs.items() if k != "include_dashboard"})
                except Exception as e:
                    raise InputError(f"--ray: could not join the Ray cluster at {address}: "
                                     f"{' '.join(str(e).split())[:300]}") from None
            else:
                # a local cluster for this campaign, on the loopback interface only
                os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
                ray.init(num_cpus=jobs or os.cpu_count(), **kwargs)
                self.started_here = True
        self.cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))

    def run(self, fn, args_of, indices):
        ray = self.ray
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        pending = list(indices)[::-1]
        running: dict = {}
        try:
            while pending or running:
                while pending and len(running) < 2 * self.cpus:
                    index = pending.pop()
                    running[remote.remote(*args_of(index))] = index
                done, _ = ray.wait(list(running), num_returns=1)
                for ref in done:
                    index = running.pop(ref)
                    try:
                        yield index, ray.get(ref), None
                    except ray.exceptions.RayError as e:
                        yield index, None, f"{type(e).__name__}: {' '.join(str(e).split())[:300]}"
        finally:
            for ref in running:
                ray.cancel(ref, force=True)
            self.close()

    def close(self) -> None:
        # a local cluster stops with its driver; a joined cluster keeps running (we only disconnect)
        if self.ray.is_initialized():
            self.ray.shutdown()
