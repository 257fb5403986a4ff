"""The one task runner: independent tasks in this process, in local worker processes, or on Dask.

A :class:`Task` is ``fn(*args, progress=callable)`` with a key (its name in messages and records),
a ``size`` in the progress bar's unit (simulated days, cases) and a ``weight`` (heavier tasks start
first, so that the short ones fill the gaps at the end).  ``fn`` calls ``progress(done)`` with the
part of its own size it has done, or never.  :meth:`Runner.run` returns the results in task order.

Backends, behind the one call:

* ``inline`` (``--serial``, or one worker): the tasks one after the other in this process;
* ``processes`` (the default): forked worker processes, ``--workers`` of them (one per core); a
  task's arguments are inherited, not pickled, so large fields and trajectories cost nothing to
  pass; the result comes back pickled;
* ``dask`` (``--scheduler ADDRESS``): a running Dask scheduler (``tcp://host:port``), or
  ``--scheduler local`` for a local cluster bound to this machine's loopback with its scratch space
  inside the study folder; the function and arguments are pickled.

A failed task raises :class:`TaskError` naming it (``on_error="raise"``), or comes back as a
:class:`TaskFailure` (``on_error="return"``), so that a campaign goes on.  ``on_result(task,
result)`` is called in this process as each task finishes (a campaign writes its record there).
While tasks run, SIGTERM is turned into an interrupt, and an interrupt stops every worker this
runner started before it propagates: no orphan keeps burning the cores.

>>> def square(x, progress=None):
...     return x * x
>>> Runner(serial=True).run([Task(f"sq{x}", square, (x,)) for x in range(4)])
[0, 1, 4, 9]
"""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import pickle
import queue
import shutil
import signal
import threading
import time
import traceback
from dataclasses import dataclass, field

from .schema import JobError

__all__ = ["Task", "TaskFailure", "TaskError", "Runner", "interrupts_as_keyboard"]

#: seconds a Dask scheduler has to answer before the connection is given up
CONNECT_TIMEOUT = 20.0


@dataclass
class Task:
    key: str
    fn: object
    args: tuple = ()
    size: float = 1.0
    weight: float = 1.0
    kwargs: dict = field(default_factory=dict)


@dataclass
class TaskFailure:
    """A task that raised: its key, the error and the end of its traceback."""
    key: str
    error: str
    traceback: str = ""


class TaskError(RuntimeError):
    """A task failed and the run asked for failures to be raised."""


_OWNER = {"pid": None}          #: the process whose SIGTERM and SIGINT are KeyboardInterrupts
_SIGNALS = (signal.SIGTERM, signal.SIGINT)      #: the signals a command turns into KeyboardInterrupt


def _terminate(signum, frame):
    if os.getpid() != _OWNER["pid"]:
        # a forked worker that has not yet reset its handlers (the signal came between the fork and its
        # first line): end as the default action would, without a traceback
        os._exit(128 + signum)
    raise KeyboardInterrupt("terminated (SIGTERM)" if signum == signal.SIGTERM else "interrupted")


@contextlib.contextmanager
def interrupts_as_keyboard():
    """SIGTERM (and SIGINT) raise KeyboardInterrupt in the main thread of this process for the
    duration (elsewhere: unchanged); a worker forked meanwhile that receives one ends quietly."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    owner, _OWNER["pid"] = _OWNER["pid"], os.getpid()
    old = {sig: signal.signal(sig, _terminate) for sig in _SIGNALS}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        _OWNER["pid"] = owner


def _start_unsignalled(process):
    """Start (fork) ``process`` with SIGTERM and SIGINT held back until the fork is done: a signal that
    arrives meanwhile is delivered after it, where its KeyboardInterrupt can be caught -- inside the
    interpreter's fork hooks (logging's lock release) it would only be printed and lost.  The child
    inherits the mask and lifts it once its own handlers are set."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        process.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _child(task: Task, counter, results, k):
    """In a forked worker: run the task, hand back its result (or its error) through the queue.  The
    result is pickled here, so that a result that cannot travel is reported as the task's failure."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)             # Ctrl-C is the parent's: it stops the workers
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
    try:
        def progress(done):
            counter.value = float(done)
        payload = pickle.dumps((k, True, task.fn(*task.args, progress=progress, **task.kwargs)))
    except BaseException as exc:                  # noqa: BLE001 - handed to the parent
        payload = pickle.dumps((k, False, TaskFailure(task.key, f"{type(exc).__name__}: {exc}",
                                                      traceback.format_exc(limit=8))))
    results.put(payload)


class Runner:
    """``Runner(workers=None, scheduler=None, serial=False)``: see the module docstring."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, serial: bool = False,
                 scratch=None, timeout: float = CONNECT_TIMEOUT):
        if workers is not None and workers < 1:
            raise JobError(f"--workers must be at least 1, got {workers}")
        self.workers = int(workers or os.cpu_count() or 1)
        self.scheduler = scheduler
        self.scratch = scratch
        self.timeout = timeout
        if scheduler:
            _check_address(scheduler)
            self.backend = "dask"
        elif serial or self.workers == 1 or "fork" not in mp.get_all_start_methods():
            self.backend = "inline"
        else:
            self.backend = "processes"
        self.used_workers = 1

    def run(self, tasks, progress=None, unit="task", desc="tasks", on_error="raise", on_result=None) -> list:
        """Run ``tasks``; returns their results (or :class:`TaskFailure`\\ s) in task order."""
        tasks = list(tasks)
        if not tasks:
            return []
        bar = progress.bar(sum(t.size for t in tasks), unit, desc) if progress is not None else None
        order = sorted(range(len(tasks)), key=lambda k: -tasks[k].weight)
        out = [None] * len(tasks)

        def finished(k, ok, value):
            out[k] = value
            if not ok and on_error == "raise":
                raise TaskError(f"{tasks[k].key}: {value.error}")
            if on_result is not None:
                on_result(tasks[k], value)
        try:
            with interrupts_as_keyboard():
                if self.backend == "inline" or (self.backend == "processes" and len(tasks) == 1):
                    # in one process the tasks' own order: tasks that share a memoised input (a
                    # campaign case's scenario) stay together; heaviest first only balances workers
                    self._inline(tasks, list(range(len(tasks))), bar, finished)
                elif self.backend == "processes":
                    self._processes(tasks, order, bar, finished)
                else:
                    self._dask(tasks, order, bar, finished)
        finally:
            if bar is not None:
                bar.close()
        return out

    # ------------------------------------------------------------------ backends
    def _inline(self, tasks, order, bar, finished):
        base = 0.0
        self.used_workers = 1
        for k in order:
            t = tasks[k]
            try:
                value, ok = t.fn(*t.args, progress=(lambda d, b=base: bar.update_to(b + d)) if bar else None,
                                 **t.kwargs), True
            except Exception as exc:             # noqa: BLE001 - reported as the task's failure
                value, ok = TaskFailure(t.key, f"{type(exc).__name__}: {exc}", traceback.format_exc(limit=8)), False
            base += t.size
            if bar is not None:
                bar.update_to(base)
            finished(k, ok, value)

    def _processes(self, tasks, order, bar, finished):
        ctx = mp.get_context("fork")
        results = ctx.Queue()
        counters = [ctx.Value("d", 0.0) for _ in tasks]
        pending = list(order)
        running = {}
        got = set()
        self.used_workers = min(self.workers, len(tasks))
        try:
            while len(got) < len(tasks):
                while pending and len(running) < self.workers:
                    k = pending.pop(0)
                    p = ctx.Process(target=_child, args=(tasks[k], counters[k], results, k), daemon=True)
                    _start_unsignalled(p)
                    running[k] = p
                try:
                    k, ok, value = pickle.loads(results.get(timeout=0.5))
                except queue.Empty:
                    dead = [k for k, p in running.items() if not p.is_alive()]
                    if dead and results.empty():
                        time.sleep(0.2)
                        if results.empty():
                            k = dead[0]
                            proc = running.pop(k)
                            proc.join()
                            got.add(k)
                            finished(k, False, TaskFailure(tasks[k].key, "its worker process died without a result "
                                                                       f"(exit code {proc.exitcode})"))
                else:
                    running.pop(k).join()
                    got.add(k)
                    counters[k].value = tasks[k].size
                    finished(k, ok, value)
                if bar is not None:
                    bar.update_to(sum(tasks[j].size if j in got else counters[j].value for j in range(len(tasks))))
        finally:
            for p in running.values():
                if p.is_alive():
                    p.terminate()
            for p in running.values():
                p.join(5.0)
                if p.is_alive():
                    p.kill()
                    p.join()

    def _dask(self, tasks, order, bar, finished):
        from dask.distributed import as_completed
        client, cluster = self._client()
        futures = {}
        try:
            self.used_workers = max(len(client.scheduler_info().get("workers", {})), 1)
            for k in order:
                t = tasks[k]
                fut = client.submit(t.fn, *t.args, key=f"{t.key}-{os.getpid()}-{time.time_ns()}", pure=False, **t.kwargs)
                futures[fut.key] = (k, fut)
            done = 0.0
            for fut in as_completed([f for _, f in futures.values()]):
                k = futures[fut.key][0]
                try:
                    value, ok = fut.result(), True
                except Exception as exc:          # noqa: BLE001 - the task's (or its worker's) failure
                    value, ok = TaskFailure(tasks[k].key, f"{type(exc).__name__}: {exc}"), False
                done += tasks[k].size
                if bar is not None:
                    bar.update_to(done)
                finished(k, ok, value)
        finally:
            with contextlib.suppress(Exception):
                client.cancel([f for _, f in futures.values()])
            with contextlib.suppress(Exception):
                client.close(timeout=10)
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close(timeout=10)
                if self.scratch:
                    shutil.rmtree(self.scratch, ignore_errors=True)

    def _client(self):
        from dask.distributed import Client, LocalCluster
        if self.scheduler == "local":
            kw = {"local_directory": str(self.scratch)} if self.scratch else {}
            cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=40, **kw)
            return Client(cluster, timeout=self.timeout), cluster
        return self._remote(), None

    def check_scheduler(self):
        """Connect to the ``--scheduler`` (not 'local') and close again: a JobError within the timeout
        when nothing that speaks Dask answers there.  Nothing to do for the other backends."""
        if self.backend == "dask" and self.scheduler != "local":
            client = self._remote()
            with contextlib.suppress(Exception):
                client.close(timeout=10)

    def _remote(self):
        """A client of the remote scheduler, within ``timeout`` seconds whatever the other end does (refuses,
        answers in another protocol, or accepts and says nothing): past it, a JobError."""
        from dask.distributed import Client
        box = {}

        def connect():
            try:
                client = Client(self.scheduler, timeout=self.timeout)
                client.scheduler_info()
                box["client"] = client
            except BaseException as exc:          # noqa: BLE001 - reported below, in the caller's thread
                box["error"] = exc
        thread = threading.Thread(target=connect, name="dask-connect", daemon=True)
        thread.start()
        thread.join(self.timeout + 5.0)
        if "client" in box:
            return box["client"]
        why = type(box["error"]).__name__ if "error" in box else "no answer"
        raise JobError(f"--scheduler {self.scheduler}: no Dask scheduler answered there within {self.timeout:g} s "
                       f"({why}); give the address a Dask scheduler prints (tcp://host:8786), or 'local'")


def _check_address(address: str):
    """Refuse what cannot be a Dask scheduler address before any connection is tried."""
    if address == "local":
        return
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    host, _, port = rest.rpartition(":")
    if scheme not in ("tcp", "tls", "inproc", "ucx") or not host or not port.isdigit():
        raise JobError(f"--scheduler {address!r}: not a Dask scheduler address (tcp://host:port, or 'local' for a "
                       "local cluster)")
