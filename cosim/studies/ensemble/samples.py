"""Samples run: in this process, in series, or as tasks of the Dask workers (their FMU copies)."""

from __future__ import annotations

import atexit
import hashlib
import math
import os
import shutil
import tempfile
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

from .. import experiments as ex
from ... import metrics
from ...master import backends
from .spec import EnsembleSpec
from .sampling import sample_parameters, sample_scenarios

__all__ = ["run_sample", "run_samples", "run_serial"]


def _row_start(spec: EnsembleSpec, sample_id: int) -> dict:
    drawn = sample_parameters(spec, sample_id)
    return {"sample": int(sample_id), "seed": [spec.seed, int(sample_id)], "motion": drawn["motion"],
            "parameters": drawn["parameters"]}


def _row_results(runs: dict) -> dict:
    """{strategy: summary + criteria} from {strategy: Response} (uncontrolled first)."""
    results, uncontrolled = {}, None
    for key, resp in runs.items():
        if key == "uncontrolled":
            uncontrolled = resp
        entry = metrics.summary(resp)
        entry["criteria"] = metrics.benchmark_criteria(resp, uncontrolled)
        results[key] = entry
    return results


def run_samples(spec: EnsembleSpec, sample_ids: Sequence[int], fmu_paths: dict) -> list:
    """The rows of several samples: every strategy of the spec on each sample.

    Row: ``{"sample", "seed": [seed, id], "motion", "parameters", "results": {strategy: {summary
    keys..., "criteria": {J1..}}}, "wall_time_s"}``; a run that fails (an FMU rejecting a step,
    a diverging plant) gives ``"error": message`` (the first failed strategy's) instead of
    ``"results"``: a deterministic failure is recorded once, not retried for ever. All runs go
    through :func:`cosim.studies.experiments.run_scenarios`: on the compiled backend every run of every
    sample in one batch call of the compiled loop, on the others one after another; a sample's
    row does not depend on which samples it was run with. ``wall_time_s``: the call's wall time
    shared out over its samples.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    sample_ids : sequence of int
        The samples.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend).

    Returns
    -------
    list of dict
        One row per sample.
    """
    t0 = time.perf_counter()
    backend = spec.resolved_backend()
    rows, jobs = [], []
    for i in sample_ids:
        row = _row_start(spec, i)
        rows.append(row)
        try:
            jobs.append((row, sample_scenarios(spec, i, backend)))
        except Exception as exc:  # noqa: BLE001 - recorded in the row, see the docstring
            row["error"] = f"{type(exc).__name__}: {exc}"
    flat = [s for _, scen in jobs for s in scen.values()]
    outcomes = iter(ex.run_scenarios(flat, fmu_paths))
    for row, scen in jobs:
        got = {key: next(outcomes) for key in scen}
        failed = next((v for v in got.values() if isinstance(v, Exception)), None)
        if failed is not None:
            row["error"] = f"{type(failed).__name__}: {failed}"
            continue
        try:
            row["results"] = _row_results({key: resp for key, (_, resp) in got.items()})
        except Exception as exc:  # noqa: BLE001 - recorded in the row, see the docstring
            row["error"] = f"{type(exc).__name__}: {exc}"
    wall = (time.perf_counter() - t0) / max(len(rows), 1)
    for row in rows:
        row["wall_time_s"] = wall
    return rows


def run_sample(spec: EnsembleSpec, sample_id: int, fmu_paths: dict) -> dict:
    """The row of one sample (:func:`run_samples`).

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    sample_id : int
        The sample.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend).

    Returns
    -------
    dict
    """
    return run_samples(spec, [sample_id], fmu_paths)[0]


def run_serial(spec: EnsembleSpec, sample_ids: Iterable[int], fmu_paths: dict) -> Iterable[dict]:
    """The plain loop, no Dask: the reference the Dask run must equal bit for bit.

    Parameters
    ----------
    spec : EnsembleSpec
        The spec.
    sample_ids : iterable of int
        The samples.
    fmu_paths : dict
        Model name -> ``.fmu`` (FMU backend).

    Yields
    ------
    dict
        One row per sample, in order.
    """
    for i in sample_ids:
        yield run_sample(spec, i, fmu_paths)


# -- worker side --------------------------------------------------------------------------------
_WORKER_FMUS: dict = {}
"""Per worker process: bundle key -> {model: path} of the FMUs unpacked there (once)."""


def fmu_bundle(fmu_paths: dict, n_stories: int) -> dict:
    """The FMU files' bytes and a key naming them, sent once to each worker."""
    from ...builds import build

    files = {m: Path(fmu_paths[m]).read_bytes() for m in ("ShearFrame", "MRDamper", "MRController")}
    digest = hashlib.sha256(b"".join(files[m] for m in sorted(files))).hexdigest()[:12]
    return {"key": f"{build.package_hash()}-{n_stories}-{digest}", "files": files}


def _worker_fmus(bundle: dict) -> dict:
    """Unpack the FMUs of a bundle once per worker process (cached by the bundle key)."""
    paths = _WORKER_FMUS.get(bundle["key"])
    if paths is None:
        folder = Path(tempfile.mkdtemp(prefix=f"mrcosim_worker_fmus_{os.getpid()}_"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        paths = {}
        for model, data in bundle["files"].items():
            p = folder / f"{model}.fmu"
            p.write_bytes(data)
            paths[model] = p
        _WORKER_FMUS[bundle["key"]] = paths
    return paths


def fmu_plugin(bundle: dict):
    """A Dask worker plugin that unpacks the FMUs on every worker, once, when the worker joins
    (also a worker restarted after a crash): the tasks carry only the bundle's key. Data
    scattered to the workers instead can be lost with a worker, which cancels the tasks that
    depend on it ("lost dependencies")."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class FmuBundle(WorkerPlugin):
        name = f"mr-cosim-fmus-{bundle['key']}"

        def __init__(self):
            self.bundle = bundle

        def setup(self, worker):
            _worker_fmus(self.bundle)

    return FmuBundle()


def sample_task(spec: EnsembleSpec, sample_ids: Sequence[int], bundle_key: str | None,
                 crash_marker: str | None = None, crash_sample: int | None = None) -> list:
    """One Dask task: the rows of a chunk of samples. ``bundle_key`` None: no FMUs (the
    compiled or direct backend). ``crash_marker`` / ``crash_sample`` are a test hook: the first
    attempt at ``crash_sample`` creates the marker file and kills its worker process
    (``os._exit``)."""
    if crash_marker is not None and crash_sample in sample_ids and not os.path.exists(crash_marker):
        Path(crash_marker).write_text(str(os.getpid()), encoding="utf-8")
        os._exit(1)
    paths = {}
    if bundle_key is not None:
        paths = _WORKER_FMUS.get(bundle_key)
        if paths is None:  # the plugin has not run here: Dask retries the task elsewhere
            raise RuntimeError(f"worker {os.getpid()}: FMU bundle {bundle_key} not installed")
    return run_samples(spec, list(sample_ids), paths)


def chunks(todo: Sequence[int], backend: str, n_workers: int) -> list:
    """The samples of each Dask task: one per task on the FMU and direct backends (a sample
    takes seconds there); on the compiled backend about four tasks per worker, so that each
    task is one batch call of the compiled loop large enough that the scheduler's cost is
    small, and the workers still share the work evenly."""
    todo = list(todo)
    if not backends.get(backend).batches or not todo:
        return [[i] for i in todo]
    size = max(1, math.ceil(len(todo) / (4 * max(n_workers, 1))))
    return [todo[k:k + size] for k in range(0, len(todo), size)]


