"""Where the batch's tasks run: in this process one after the other, or on Dask (an existing
client, a scheduler's address, or a LocalCluster started here), a bounded number in flight."""

from __future__ import annotations

import os

from ..._extras import require

__all__ = ["QUIET_WORKERS", "start"]

#: The Dask settings of the local cluster the batch starts (see docs/batch.md for a cluster of your own).
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.interval": "5s",
                 "distributed.admin.tick.interval": "1s"}


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _InProcess:
    """Runs the tasks here, one after the other: the baseline, and the batch without Dask."""

    workers = 1

    def map_unordered(self, calls, written=None):
        for fn, args in calls:
            try:
                yield args, fn(*args), None
            except Exception as exc:  # noqa: BLE001 - reported as the sample's failure
                yield args, None, exc


class _OnDask:
    """Runs the tasks on a Dask client, a bounded number in flight (memory stays bounded however
    many samples there are)."""

    def __init__(self, client):
        self.client = client
        self.workers = max(1, len(client.scheduler_info().get("workers", {})))

    def map_unordered(self, calls, written=None):
        """`written(args)`: the result as the task wrote it to disk, or None; read there rather than
        fetched from the worker (a round trip a task less)."""
        from distributed import as_completed

        calls = iter(calls)
        args_of = {}
        done = as_completed()

        def submit():
            for fn, args in calls:
                fut = self.client.submit(fn, *args, pure=False)
                args_of[fut.key] = args
                done.add(fut)
                return True
            return False

        for _ in range(4 * self.workers + 4):
            if not submit():
                break
        for fut in done:
            args = args_of.pop(fut.key)
            try:
                result = written(args) if written and fut.status == "finished" else None
                yield args, fut.result() if result is None else result, None
            except Exception as exc:  # noqa: BLE001 - a worker lost too often, or the task itself
                yield args, None, exc
            fut.release()
            submit()


def start(client=None, workers: int | None = None, scheduler: str | None = None):
    """(executor, close): an executor whose ``map_unordered(calls, written=None)`` yields
    ``(args, result, exception)`` per ``(fn, args)`` call as each finishes, and the function that
    stops what was started for it. `client` first, else `scheduler`, else a LocalCluster of
    `workers` processes (default: the cores); ``workers=0``: in this process."""
    if client is not None:
        return _OnDask(client), lambda: None
    if workers == 0 and scheduler is None:
        return _InProcess(), lambda: None
    distributed = require("distributed", "mvmocap batch on Dask")
    if scheduler is not None:
        try:
            c = distributed.Client(scheduler, timeout="10s")
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(f"scheduler: cannot use {scheduler!r} ({exc})") from exc
        return _OnDask(c), c.close
    import dask

    # No dashboard, so no use for the workers' statistical profiler, which samples the running task
    # every 10 ms; coarser system monitoring. Together about 5 % more samples per second here.
    with dask.config.set(QUIET_WORKERS):
        cluster = distributed.LocalCluster(n_workers=workers or _cores(), threads_per_worker=1, processes=True,
                                           dashboard_address=None)
    c = distributed.Client(cluster)

    def close():
        c.close()
        cluster.close()

    return _OnDask(c), close
