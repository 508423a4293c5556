"""Where a study's tasks run: in this process, on a local Dask cluster, or on any Dask scheduler.

A task is plain data (paths, names, numbers) and its function a module-level function, so a worker needs
nothing but this package.  :meth:`Cluster.map` gives the results in the tasks' order (what an optimiser needs
to be the same on any number of workers); :meth:`Cluster.completed` gives them as they finish (what a study
writes as it goes).
"""
from __future__ import annotations

import hashlib
import json
import os


#: Dask's settings for a local cluster: no profiler, and its periodic checks at intervals a study's tasks (tens
#: of milliseconds each, a batch of them seconds) cannot tell from Dask's defaults
QUIET = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "500ms",
         "distributed.admin.system-monitor.interval": "2s", "distributed.admin.system-monitor.gil.enabled": False,
         "distributed.worker.memory.monitor-interval": "1s"}


class ClusterError(ValueError):
    """A scheduler that cannot be reached: the message names ``--scheduler``."""


class Cluster:
    """``"none"``: in this process; ``"local"`` (or None): a LocalCluster of ``workers`` processes; else a Dask
    scheduler's address.  A context manager."""

    def __init__(self, scheduler: str | None, workers: int | None):
        self.scheduler = scheduler or "local"
        self.workers = workers or os.cpu_count() or 1
        self.client = self._cluster = None

    def __enter__(self):
        if self.scheduler == "none":
            return self
        import logging

        from distributed import Client, LocalCluster
        if self.scheduler == "local":
            # processes, one thread each: a pythonfmu FMU holds the interpreter's lock while it steps.  No
            # dashboard: Dask starts its scheduler's HTTP server whatever it is told (dask/distributed #8136),
            # on a free loopback port, and it is stopped at once.  The workers' malloc keeps its own
            # thresholds: Dask's MALLOC_TRIM_THRESHOLD_ (65536) fixes them, so that every array above 128 kB
            # (a run's signals of 20,000 samples) is mapped and unmapped anew, 13 ms of system CPU a run
            # (docs/studies.md); a run's memory is small and given back when the worker ends.  And the cluster
            # keeps quiet: Dask's defaults sample each worker's stack every 10 ms (its profiler), check every
            # event loop every 20 ms and each worker's memory every 100 ms, so that an idle cluster of two
            # workers takes 17 % of a core (5.1 s of CPU in 30 s, 0.5 s with these; docs/studies.md), on the
            # cores its runs need
            import dask
            environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()
                       if k != "MALLOC_TRIM_THRESHOLD_"}
            with dask.config.set({"distributed.nanny.pre-spawn-environ": environ, **QUIET}):
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                             dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                                             # a worker's errors reach the study as its tasks' exceptions
                                             # (and a lost worker's tasks run elsewhere): what Dask logs beside
                                             # them, such as a heartbeat that finds the scheduler gone while a
                                             # study ends on Ctrl-C, is no line for the user
                                             silence_logs=logging.CRITICAL)
            server = getattr(self._cluster.scheduler, "http_server", None)
            if server is not None:
                server.stop()
                self._cluster.scheduler.services.pop("dashboard", None)
            with dask.config.set(QUIET):
                self.client = Client(self._cluster)
        else:
            _reachable(self.scheduler)
            try:
                self.client = Client(self.scheduler, timeout="5s")
            except (OSError, TimeoutError, ValueError) as err:
                raise ClusterError(f"--scheduler {self.scheduler}: cannot reach the Dask scheduler "
                                   f"({type(err).__name__}: {err})") from None
        return self

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
        return False

    def completed(self, function, tasks, name: str = "task"):
        """``function(task)`` of every task, as each completes.

        Yields
        ------
        object
        """
        if self.client is None:
            for task in tasks:
                yield function(task)
            return
        from distributed import as_completed
        futures = [self.client.submit(function, task, pure=False, key=f"{name}-{_key(task)}") for task in tasks]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            for future in futures:
                future.cancel()

    def map(self, function, tasks, name: str = "task") -> list:
        """``function(task)`` of every task, in the tasks' order.

        Returns
        -------
        list
        """
        tasks = list(tasks)
        if self.client is None:
            return [function(task) for task in tasks]
        futures = [self.client.submit(function, task, pure=False, key=f"{name}-{k}-{_key(task)}")
                   for k, task in enumerate(tasks)]
        try:
            return self.client.gather(futures)
        finally:
            for future in futures:
                future.cancel()


def _reachable(address: str) -> None:
    """Refuse at once a tcp:// scheduler that nothing listens at (Dask would retry until its timeout)."""
    import socket
    from urllib.parse import urlsplit
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp" or not parts.hostname or parts.port is None:
        return  # another protocol or no port: Dask's own connection decides
    try:
        socket.create_connection((parts.hostname, parts.port), timeout=5).close()
    except OSError as err:
        raise ClusterError(f"--scheduler {address}: cannot reach the Dask scheduler ({err.strerror or err})") from None


def _short(value) -> str:
    if isinstance(value, (bytes, bytearray)):
        return hashlib.sha1(value).hexdigest()
    return repr(value)


def _key(task) -> str:
    first = task["samples"][0][0] if isinstance(task, dict) and task.get("samples") else 0
    # a shipped FMU's bytes enter the key by their digest, not as a repr of megabytes
    digest = hashlib.sha1(json.dumps(task, sort_keys=True, default=_short).encode()).hexdigest()[:12]
    return f"{first}-{digest}"
