"""Independent study tasks in forked worker processes, with a shared progress clock.

Each task is ``fn(*args, progress=callable)``; it runs in its own forked process (the
job, fields and arrays are inherited, not pickled) and reports the time it has reached
through a shared value.  Results come back through a queue; an exception in a task is
raised in the parent with the task named.  ``workers = 1`` runs the tasks in this process.
"""
from __future__ import annotations

import multiprocessing as mp
import queue


def _run(fn, args, counter, results, k):
    try:
        def progress(t):
            counter.value = t
        results.put((k, "ok", fn(*args, progress=progress)))
    except BaseException as exc:                  # noqa: BLE001 - handed to the parent, which raises it
        results.put((k, "error", f"{type(exc).__name__}: {exc}"))


def run_tasks(tasks, workers: int, progress=None):
    """[(name, fn, args), ...] -> [result, ...] in task order."""
    if workers <= 1 or len(tasks) == 1:
        out = []
        for name, fn, args in tasks:
            out.append(fn(*args, progress=progress))
        return out
    ctx = mp.get_context("fork")
    results = ctx.Queue()
    counters = [ctx.Value("d", 0.0) for _ in tasks]
    pending = list(range(len(tasks)))
    running = {}
    got = {}
    try:
        while len(got) < len(tasks):
            while pending and len(running) < workers:
                k = pending.pop(0)
                p = ctx.Process(target=_run, args=(tasks[k][1], tasks[k][2], counters[k], results, k), daemon=True)
                p.start()
                running[k] = p
            try:
                k, status, value = results.get(timeout=0.5)
                got[k] = (status, value)
                running.pop(k).join()
            except queue.Empty:
                dead = [k for k, p in running.items() if not p.is_alive()]
                if dead and results.empty():
                    raise RuntimeError(f"task {tasks[dead[0]][0]!r}: its worker process died without a result")
            if progress is not None:
                progress(min(c.value for c in counters))
    finally:
        for p in running.values():
            if p.is_alive():
                p.terminate()
            p.join()
    for k, (status, value) in sorted(got.items()):
        if status != "ok":
            raise RuntimeError(f"{tasks[k][0]}: {value}")
    return [got[k][1] for k in range(len(tasks))]
