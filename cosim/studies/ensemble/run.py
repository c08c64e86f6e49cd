"""An ensemble run on Dask (a local cluster or a scheduler), resumable from its results file."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from .. import experiments as ex
from ...master import backends
from .spec import EnsembleError, EnsembleSpec, RESULTS_FILE
from .results_file import append_jsonl, check_header, read_results
from .samples import chunks, fmu_bundle, fmu_plugin, sample_task

__all__ = ["connect", "run_ensemble"]


# -- the run --------------------------------------------------------------------------------------
def connect(scheduler: str | None, workers: int | None, connect_timeout_s: float):
    """A Dask client: to a running scheduler, or to a local cluster started here.

    Parameters
    ----------
    scheduler : str or None
        Scheduler address; None: a local cluster.
    workers : int or None
        Workers of the local cluster (default: the number of CPUs); not with ``scheduler``.
    connect_timeout_s : float
        How long to wait for a scheduler [s].

    Returns
    -------
    tuple
        ``(client, cluster)``; ``cluster`` is None for a remote scheduler.

    Raises
    ------
    EnsembleError
        Naming the command-line option for a bad value or a failed connection.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise EnsembleError(f"--workers {workers}: not with --scheduler (the cluster has its own workers)")
        try:
            return Client(scheduler, timeout=f"{connect_timeout_s}s"), None
        except Exception as exc:  # noqa: BLE001 - any failure to connect is the same error to the user
            raise EnsembleError(f"--scheduler {scheduler}: cannot connect ({type(exc).__name__}: {exc})") from None
    n = workers if workers is not None else (os.cpu_count() or 1)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise EnsembleError(f"--workers {workers!r}: must be an integer >= 1")
    import logging

    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_ensemble(spec: EnsembleSpec, out_dir, *, scheduler: str | None = None, workers: int | None = None,
                 fmu_dir: Path | None = None, progress: Callable[[int, int], None] | None = None,
                 on_row: Callable[[dict], None] | None = None, retries: int = 2,
                 connect_timeout_s: float = 10.0, _crash_marker: str | None = None,
                 _crash_sample: int | None = None) -> dict:
    """Run the samples not yet in ``out_dir/samples.jsonl`` on Dask, appending each as it ends.

    ``progress(done, total)`` after each sample (and once at the start); ``on_row(row)`` after
    each row is on disk (a test hook: raising KeyboardInterrupt there is a Ctrl-C). Every
    check (spec hash against an existing file, the scheduler connection) happens before the
    file is created. Returns ``{"path", "done", "new", "rows": {id: row}}``.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    out_dir : str or Path
        Results folder.
    scheduler : str, optional
        A Dask scheduler's address; default a local cluster.
    workers : int, optional
        Local cluster size.
    fmu_dir : Path, optional
        Built FMUs (FMU backend).
    progress : callable, optional
        ``progress(done, total)``.
    on_row : callable, optional
        ``on_row(row)`` after each row is on disk.
    retries : int
        Retries of a failed task.
    connect_timeout_s : float
        How long to wait for the scheduler [s].
    _crash_marker, _crash_sample
        Test hooks (a worker crash on a sample).

    Returns
    -------
    dict
        ``{"path", "done", "new", "rows": {id: row}}``.
    """
    out_dir = Path(out_dir)
    path = out_dir / RESULTS_FILE
    spec_hash = spec.spec_hash()
    header, rows = read_results(path)
    check_header(path, header, spec_hash)
    todo = [i for i in range(spec.samples) if i not in rows]
    total = spec.samples
    if progress:
        progress(total - len(todo), total)
    if not todo:
        return {"path": path, "done": len(rows), "new": 0, "rows": rows}
    backend = spec.resolved_backend()
    client, cluster = connect(scheduler, workers, connect_timeout_s)
    futures = []
    try:
        bundle_key = None
        if backends.get(backend).runs_fmus:
            with ex.fmu_folder(spec.base.structure.stories, fmu_dir) as fmu_paths:
                bundle = fmu_bundle(fmu_paths, spec.base.structure.stories)
            client.register_plugin(fmu_plugin(bundle))
            bundle_key = bundle["key"]
        out_dir.mkdir(parents=True, exist_ok=True)
        header, rows = read_results(path, repair=True)  # again: another run may have written meanwhile
        check_header(path, header, spec_hash)
        from distributed import as_completed

        from ...master import package_versions

        n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
        futures = [client.submit(sample_task, spec, chunk, bundle_key, _crash_marker, _crash_sample, pure=False,
                                 retries=retries)
                   for chunk in chunks([i for i in todo if i not in rows], backend, n_workers)]
        new = 0
        with open(path, "a", encoding="utf-8") as fh:
            if header is None:
                append_jsonl(fh, {"kind": "mr-cosim ensemble", "spec_hash": spec_hash, "spec": spec.to_dict(),
                             "backend": backend, "versions": package_versions()})
            for fut in as_completed(futures):
                for row in fut.result():
                    if row["sample"] in rows:  # cannot happen with one writer; never write a sample twice
                        continue
                    append_jsonl(fh, row)
                    rows[row["sample"]] = row
                    new += 1
                    if progress:
                        progress(len(rows), total)
                    if on_row:
                        on_row(row)
    finally:
        for fut in futures:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
    return {"path": path, "done": len(rows), "new": new, "rows": rows}


