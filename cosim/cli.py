"""The ``mr-cosim`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# Nothing heavier than argparse at import: ``mr-cosim --help`` and every command's ``--help``
# answer at once; each command imports what it uses (tests/repository/test_startup.py checks).

DEFAULT_RESULTS = Path("results")
#: ``cosim.master.BACKENDS`` (tests/repository/test_startup.py checks that the two agree).
BACKEND_CHOICES = ("fmu", "direct", "compiled")
#: ``cosim.builds.build.DEFAULT_OUT_DIR`` (tests/repository/test_startup.py checks that the two agree).
DEFAULT_FMU_DIR = Path("build") / "fmus"
#: ``cosim.master.results.SUFFIXES``, the first the default format (tests/repository/test_startup.py checks).
TIME_HISTORY_SUFFIXES = {"arrow": ".arrow", "csv": ".csv"}
#: ``cosim.studies.reproduce.REPRODUCTIONS`` (tests/repository/test_startup.py checks that the two agree).
REPRODUCTIONS = ("dyke1996",)
FORMAT_HELP = ("file format of the time histories: arrow (default: an Arrow IPC file, exact, streamed as the run "
               "goes, read by pyarrow, pandas.read_feather, polars, R arrow) or csv (the same values as text, "
               "for spreadsheets; much slower to write)")


def _positive_stories(text: str) -> int:
    from .builds import build as fmu_build

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--stories {text!r}: must be an integer") from None
    try:
        return fmu_build.check_stories(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def cmd_build(args) -> int:
    """``mr-cosim build``: write the FMUs (and, with ``--native``, MRControllerNative.fmu).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        Exit status.
    """
    from .builds import build as fmu_build

    out = Path(args.out)
    models = fmu_build.available_models()
    print(f"building {', '.join(models)} ({args.stories} stories) into {out}/")
    for name in models:
        path = fmu_build.build_fmu(name, out, args.stories)
        print(f"  {path}")
    if args.native:
        from . import native

        print(f"building {native.MODEL_IDENTIFIER} (C99, {args.stories} stories) into {out}/")
        try:
            path = native.build_native_fmu(out, args.stories, win64=True if args.win64 else None)
        except RuntimeError as exc:
            print(f"mr-cosim build --native: {exc}", file=sys.stderr)
            return 2
        print(f"  {path}")
    return 0


def cmd_docs(args) -> int:
    """Write (or ``--check``) every generated section of the checkout's documentation.

    Parameters
    ----------
    args : argparse.Namespace
        ``check``: only report stale sections.

    Returns
    -------
    int
        0, or 1 when ``--check`` finds a stale section.
    """
    from .builds import docs

    if not (docs.ROOT / "docs").is_dir():
        raise ValueError(f"{docs.ROOT}: not a checkout of mr-cosim (no docs/); run it from the source tree")
    changed = docs.write_all(check=args.check)
    for path in changed:
        print(f"{'stale' if args.check else 'wrote'} {path.relative_to(docs.ROOT)}")
    if not changed:
        print("every generated section is up to date")
    return 1 if (args.check and changed) else 0


def cmd_validate(args) -> int:
    """``mr-cosim validate``: fmpy's validation of every FMU in a folder.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        0 if every FMU is clean, else 1.
    """
    from .builds import build as fmu_build

    folder = Path(args.dir)
    if not folder.is_dir():
        print(f"mr-cosim validate: {folder}: no such folder (build the FMUs first: mr-cosim build)",
              file=sys.stderr)
        return 2
    paths = sorted(folder.glob("*.fmu"))
    if not paths:
        print(f"mr-cosim validate: {folder}: no .fmu files (build them first: mr-cosim build)", file=sys.stderr)
        return 2
    failed = 0
    for path, problems in fmu_build.validate(paths).items():
        if problems:
            failed += 1
            print(f"{path}: {len(problems)} problem(s)")
            for problem in problems:
                print(f"  - {problem}")
        else:
            print(f"{path}: valid (fmpy validate: 0 problems)")
    return 1 if failed else 0


def progress_bars(desc: str, total: int):
    """A tqdm bar for one run (shown on a terminal; tqdm stays quiet when stderr is not one).

    Parameters
    ----------
    desc : str
        What runs.
    total : int
        Steps of the run.

    Returns
    -------
    callable or None
        ``progress(k, n_steps)`` for :meth:`cosim.master.CoSimulation.run`; None when stderr is
        not a terminal (tqdm would show nothing there, so it is not even imported).
    """
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", unit_scale=True, leave=False, disable=None,
               mininterval=0.5)
    state = {"done": 0}

    def update(k, n):
        bar.update(k - state["done"])
        state["done"] = k
        if k >= n:
            bar.close()

    return update


def _load_scenario(path, backend=None):
    from .scenarios import scenario as sc

    s = sc.load(path) if path else sc.Scenario(name="default")
    if backend:  # checked again: a backend may not run the scenario's structure
        s = sc.validate(s.replace(simulation={"backend": backend}), f"{path or 'default'} (--backend {backend})")
    return s


def _fmus_for(s, args):
    """The FMU folder context of a run: built (or --fmus) for the FMU backend, none otherwise."""
    from . import runs

    return runs.fmus_for(s, args.fmus, args.native_controller)


def _run_imports(s, fmt) -> tuple:
    """What ``mr-cosim run`` imports after it has the ground motion: the FMU modules whose
    variable tables name the parameters (the controller's only with a damper), pyarrow for an
    Arrow file."""
    damper = ("fmus.controller.mr_controller_fmu",) if s.damper.enabled else ()
    return ("fmus.damper.mr_damper_fmu",) + damper + (("pyarrow",) if fmt == "arrow" else ())


def _ground_motion_while_importing(s, fmt):
    """``scenario.ground_motion(s)`` made on a second thread while this one imports
    :func:`_run_imports` (a long random motion takes a while to make, numpy mostly outside the
    GIL; the imports hold the GIL and would otherwise only start after it). Its exceptions are
    raised here."""
    import importlib
    from concurrent.futures import ThreadPoolExecutor

    from .scenarios import scenario as sc

    with ThreadPoolExecutor(max_workers=1) as pool:
        making = pool.submit(sc.ground_motion, s)
        for name in _run_imports(s, fmt):
            importlib.import_module(name)
        return making.result()


def _kept_of_stopped_run(exc, s, json_path: Path, data_path: Path) -> str:
    """The JSON record of a run that stopped (``run.stopped``, ``run.error``; no metrics) beside
    the rows it recorded; what the error line says was kept."""
    histories = getattr(exc, "time_histories", None)
    if not histories or not histories.get("rows"):
        return "nothing was recorded before it"
    rows = histories["rows"]
    last = (rows - 1) * s.simulation.decimation * s.simulation.step_s
    if exc.result is None:
        return f"kept the {rows} rows recorded before it (t = 0 to {last:g} s) in {data_path}"
    exc.result.info.update(time_histories=histories, stopped=True, error=str(exc))
    exc.result.write_json(json_path, scenario=s.to_dict(), metrics=None)
    return f"kept the {rows} rows recorded before it (t = 0 to {last:g} s) in {data_path} and {json_path}"


def cmd_run(args) -> int:
    """``mr-cosim run``: one scenario; time histories (Arrow or CSV, streamed) and a JSON record.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        Exit status.
    """
    from . import runs

    s = _load_scenario(args.scenario, args.backend)
    out = Path(args.out) if args.out else DEFAULT_RESULTS / s.name
    motion = _ground_motion_while_importing(s, args.format)  # a bad record fails here, before anything is written
    steps = int(round(runs.duration_of(s, motion) / s.simulation.step_s))
    data_path = out / f"{s.name}{TIME_HISTORY_SUFFIXES[args.format]}"  # its folder made when the run starts
    from .master.failure import RunError

    try:
        result, summary = runs.run(s, fmus=args.fmus, native_controller=args.native_controller, path=data_path,
                                   fmt=args.format, progress=progress_bars(s.name, steps), motion=motion)
    except RunError as exc:
        print(f"mr-cosim run: {exc}; {_kept_of_stopped_run(exc, s, out / f'{s.name}.json', data_path)}",
              file=sys.stderr)
        return 2
    json_path = result.write_json(out / f"{s.name}.json", scenario=s.to_dict(), metrics=summary)
    rows = result.info["time_histories"]["rows"]
    print(f"{s.name}: {rows} rows, {result.info.get('wall_time_s', float('nan')):.2f} s wall time")
    if summary is None:
        print("(the scenario's outputs leave out signals the summary needs: no metrics)")
        print(f"wrote {data_path} and {json_path}")
        return 0
    for i, (pk, rms) in enumerate(zip(summary["peak_abs_accel_m_per_s2"], summary["rms_abs_accel_m_per_s2"]), 1):
        print(f"  floor {i}: peak {pk:.3f} m/s2, rms {rms:.3f} m/s2, peak drift {1e3 * summary['peak_drift_m'][i - 1]:.3f} mm")
    if summary.get("peak_damper_force_N") is not None:
        print(f"  peak damper force {summary['peak_damper_force_N']:.1f} N")
    if "residual_drift_m" in summary:
        print("  residual drift [mm] " + ", ".join(f"{1e3 * v:.3f}" for v in summary["residual_drift_m"])
              + f" (mean over the run's last {runs.RESIDUAL_WINDOW_S:g} s)")
    if "peak_ductility" in summary:
        print("  peak ductility " + ", ".join(f"{v:.3f}" for v in summary["peak_ductility"])
              + f" (stories beyond yield: {summary['plastic_connections']})")
    print(f"wrote {data_path} and {json_path}")
    return 0


def cmd_compare(args) -> int:
    """``mr-cosim compare``: every strategy on El Centro and on random motion.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        Exit status.
    """
    from .studies import experiments

    s = _load_scenario(args.scenario, args.backend)
    out = Path(args.out) if args.out else DEFAULT_RESULTS / "compare"
    with _fmus_for(s, args) as paths:
        report = experiments.compare(s, out, paths, progress=progress_bars, fmt=args.format)
    print(report["table"])
    print("\nJ1-J6, J11-J14: Ohtori et al. (2004) criteria, normalised by the uncontrolled run of the same motion")
    if s.structure.opensees_script:
        print("OpenSees structure: residual drift = the mean drift over the run's last "
              f"{experiments.RESIDUAL_WINDOW_S:g} s; where the script gives YIELD_DRIFT_M: peak ductility (story drift / "
              "yield drift), the stories beyond yield and J7, J9, J10 (Ohtori et al. 2004, the stories as the connections)")
    for f in report["files"]:
        print(f"wrote {f}")
    return 0


def cmd_reproduce(args) -> int:
    """``mr-cosim reproduce``: a published table run again, beside the published values.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        Exit status.
    """
    from .studies import reproduce

    out = Path(args.out) if args.out else DEFAULT_RESULTS / "reproduce" / args.name
    report = reproduce.reproduce(args.name, out, backend=args.backend)
    print(f"{args.name}: Table 2 (x, d: peak floor displacement and story drift [cm]; a: peak absolute "
          "acceleration [cm/s2]; f: peak damper force [N])")
    print(report["table"])
    print("clipped-optimal row against the control weight q/r (the design's: 1e15), difference from Table 2:")
    print(report["sensitivity"])
    for f in report["files"]:
        print(f"wrote {f}")
    return 0


def cmd_hysteresis(args) -> int:
    """``mr-cosim hysteresis``: the damper's force-velocity loops (the paper's Fig 3).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        Exit status.
    """
    from .studies import experiments

    out = Path(args.out) if args.out else DEFAULT_RESULTS / "hysteresis"
    with experiments.fmu_folder(3, args.fmus) as paths:
        report = experiments.hysteresis(out, paths, preset=args.preset, progress=progress_bars)
    for row in report["rows"]:
        print(f"{row['voltage_V']:5.3f} V: peak force {row['peak_force_N']:7.1f} N, "
              f"identified-model force NRMSE over the last period {row['nrmse_last_period']:.3f}")
    for f in report["files"]:
        print(f"wrote {f}")
    return 0


def cmd_ssp(args) -> int:
    """``mr-cosim ssp``: the scenario as an SSP 1.0 package.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        Exit status.
    """
    from .studies import experiments
    from .builds import ssp

    s = _load_scenario(args.scenario)
    out = Path(args.out)
    if out.suffix != ".ssp":
        raise ValueError(f"{out}: the output file must end in .ssp")
    with experiments.fmu_folder(s.structure.stories, args.fmus) as paths:
        path = ssp.export_scenario_ssp(out, {m: p for m, p in paths.items()}, s)
    print(f"wrote {path}: SSP 1.0 (SystemStructure.ssd, the four FMUs incl. the GroundTable record, "
          f"parameter values); run it in any SSP master, e.g. libcosim")
    return 0


def cmd_ensemble(args) -> int:
    """``mr-cosim ensemble``: a Monte Carlo study on Dask.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        Exit status.
    """
    from tqdm import tqdm

    from .studies import ensemble

    spec = ensemble.load_spec(args.spec)
    if args.backend:
        import dataclasses

        from .scenarios import scenario as sc

        spec = dataclasses.replace(spec, backend=args.backend)
        # a backend may not run the base scenario's structure: one line before any work
        sc.validate(spec.base.replace(simulation={"backend": spec.resolved_backend()}),
                    f"{args.spec} (--backend {args.backend}): scenario {spec.base_name!r}")
    out = Path(args.out) if args.out else DEFAULT_RESULTS / f"ensemble_{spec.name}"
    bar = tqdm(total=spec.samples, desc=f"ensemble {spec.name}", unit="sample", disable=None, mininterval=0.5)

    def progress(done, total):
        bar.update(done - bar.n)

    try:
        report = ensemble.run_ensemble(spec, out, scheduler=args.scheduler, workers=args.workers, fmu_dir=args.fmus,
                                       progress=progress)
    except KeyboardInterrupt:
        bar.close()
        _, rows = ensemble.read_results(out / ensemble.RESULTS_FILE)
        print(f"interrupted: {len(rows)} of {spec.samples} samples saved in {out / ensemble.RESULTS_FILE}; "
              "run the same command again to finish", file=sys.stderr)
        return 130
    bar.close()
    written = ensemble.write_summary(spec, report["rows"], out)
    print(written["text"])
    print(f"{report['done']} samples ({report['new']} new) in {report['path']}")
    for f in written["files"]:
        print(f"wrote {f}")
    return 0


def cmd_tune(args) -> int:
    """``mr-cosim tune``: a design study.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`make_parser`).

    Returns
    -------
    int
        Exit status.
    """
    import dataclasses

    from tqdm import tqdm

    from .studies import tune

    spec = tune.load_study(args.spec)
    if args.budget is not None:
        if args.budget < 2 * spec.population:
            raise tune.StudyError(f"--budget {args.budget}: expected at least 2 * population = {2 * spec.population}")
        spec = dataclasses.replace(spec, budget=args.budget)
    out = Path(args.out) if args.out else DEFAULT_RESULTS / f"tune_{spec.name}"
    bar = tqdm(total=1, desc=f"tune {spec.name}", unit="eval", disable=None, mininterval=0.5)

    def progress(done, total):
        bar.total = total
        bar.update(done - bar.n)

    try:
        summary = tune.run_study(spec, out, scheduler=args.scheduler, workers=args.workers, progress=progress)
    except KeyboardInterrupt:
        bar.close()
        print(f"interrupted: the evaluations so far are in {out / tune.EVALUATIONS_FILE}; run the same command "
              "again to resume", file=sys.stderr)
        return 130
    bar.close()
    print((out / "summary.md").read_text(encoding="utf-8"))
    for f in summary["files"]:
        print(f"wrote {f}")
    return 0


def cmd_identify(args) -> int:
    """``mr-cosim identify``: fit a damper model to a measured record and write the results.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``data``, ``model``, ``out``, ``train_until``, ``columns``).

    Returns
    -------
    int
        The exit status (0).
    """
    from . import identification as identify

    out = Path(args.out) if args.out else DEFAULT_RESULTS / f"identify_{Path(args.data).stem}"
    # every check (file, columns, cells, times, window, voltage) and the fit run before anything is written
    report = identify.identify(args.data, args.model, train_until=args.train_until, columns=args.columns,
                               log=print)
    fit = report["fit"]["scores"]
    print(f"{args.model} fit: force NRMSE {fit['fit']['nrmse']:.4f} on the fit window, "
          f"{fit['held_out']['nrmse']:.4f} held out (peak force error {100 * fit['held_out']['peak_force_error']:+.1f} %, "
          f"largest error {fit['held_out']['max_abs_error_N']:.4g} N); offset {report['fit']['force_offset_N']:.4g} N")
    for name, value in report["fit"]["parameters"].items():
        print(f"  {name} = {value:.6g}")
    if report["fit"]["at_fit_bounds"]:
        print(f"  at a fit bound (not determined by the data): {', '.join(report['fit']['at_fit_bounds'])}")
    paper = report["paper_route"]
    if paper["error"]:
        print(f"paper's route (adaptive identification, eqs 4-6): not run: {paper['error']}")
    else:
        held = paper["scores"]["held_out"]["nrmse"] if paper["scores"] else float("nan")
        print("paper's route (adaptive identification, eqs 4-6, offline over the fit window): ends at "
              + ", ".join(f"{k} {v:.4g}" for k, v in paper["end_estimates"].items())
              + f" (sigma_1 fixed {paper['sigma_1_fixed']:.4g}); held-out force NRMSE {held:.4f}")
    print(f"identified in {report['wall_time_s']:.1f} s")
    for f in identify.write_outputs(report, out):
        print(f"wrote {f}")
    return 0


def _train_until(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--train-until {text!r}: must be a time in seconds") from None
    return value


def make_parser() -> argparse.ArgumentParser:
    """The command line of ``mr-cosim``, one sub-command per job.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = argparse.ArgumentParser(
        prog="mr-cosim",
        description="Adaptive semi-active MR-damper control as FMI 2.0 co-simulation FMUs.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs (MRDamper, MRController, ShearFrame, GroundTable; --native: MRControllerNative)")
    p.add_argument("--out", default=str(DEFAULT_FMU_DIR), help="output folder (default: %(default)s)")
    p.add_argument("--stories", type=_positive_stories, default=3,
                   help="number of stories of the structure and the controller (default: %(default)s)")
    p.add_argument("--native", action="store_true",
                   help="also build MRControllerNative.fmu: the controller compiled from C, runs without "
                        "Python (needs a C compiler; adds a win64 binary if x86_64-w64-mingw32-gcc is installed)")
    p.add_argument("--win64", action="store_true", help="with --native: require the win64 binary")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("validate", help="validate every .fmu in a folder with fmpy; non-zero exit on any problem")
    p.add_argument("dir", nargs="?", default=str(DEFAULT_FMU_DIR),
                   help="folder with the FMUs (default: %(default)s)")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("docs", help="write the generated sections of the documentation (FMU variable tables, "
                                    "results and study tables, the native header's constants); --check: only compare")
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if a section is stale")
    p.set_defaults(func=cmd_docs)

    p = sub.add_parser("run", help="run one scenario (TOML); write the time histories (Arrow or CSV) and a JSON summary")
    p.add_argument("scenario", nargs="?", help="scenario file (default: the default benchmark)")
    p.add_argument("--out", help="output folder (default: results/<scenario name>)")
    p.add_argument("--fmus", type=Path, help="folder with prebuilt FMUs (default: build them)")
    p.add_argument("--native-controller", action="store_true",
                   help="run the controller from MRControllerNative.fmu (the C build) instead of MRController.fmu")
    p.add_argument("--backend", choices=BACKEND_CHOICES,
                   help="override the scenario's [simulation] backend: fmu (the FMUs through fmpy), direct (the "
                        "same physics in Python, no FMI) or compiled (the whole closed loop in C, the same bits "
                        "as direct; needs a C compiler, else direct)")
    p.add_argument("--format", choices=tuple(TIME_HISTORY_SUFFIXES), default="arrow", help=FORMAT_HELP)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("compare", help="every strategy on El Centro and on random ground motion (paper Fig 5)")
    p.add_argument("scenario", nargs="?", help="base scenario (default: the default benchmark)")
    p.add_argument("--out", help="output folder (default: results/compare)")
    p.add_argument("--fmus", type=Path, help="folder with prebuilt FMUs (default: build them)")
    p.add_argument("--native-controller", action="store_true",
                   help="run the controller from MRControllerNative.fmu (the C build) instead of MRController.fmu")
    p.add_argument("--backend", choices=BACKEND_CHOICES,
                   help="override the scenario's [simulation] backend: fmu (the FMUs through fmpy), direct (the "
                        "same physics in Python, no FMI) or compiled (the whole closed loop in C, the same bits "
                        "as direct; needs a C compiler, else direct)")
    p.add_argument("--format", choices=tuple(TIME_HISTORY_SUFFIXES), default="arrow", help=FORMAT_HELP)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("reproduce", help="a published result run again: Dyke et al. (1996) Table 2 (dyke1996), "
                                         "each entry beside the published value and its relative difference")
    p.add_argument("name", choices=REPRODUCTIONS, help="the published result")
    p.add_argument("--out", help="output folder (default: results/reproduce/NAME)")
    p.add_argument("--backend", choices=("compiled", "direct"), default="compiled",
                   help="compiled (default; the direct backend without a C compiler) or direct (the same bits)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("hysteresis", help="damper force-velocity loops at constant voltages, plant vs identified model (paper Fig 3)")
    p.add_argument("--out", help="output folder (default: results/hysteresis)")
    p.add_argument("--preset", default="spencer1997", help="plant damper preset (default: %(default)s)")
    p.add_argument("--fmus", type=Path, help="folder with prebuilt FMUs (default: build them)")
    p.set_defaults(func=cmd_hysteresis)

    p = sub.add_parser("ssp", help="write the scenario as an SSP 1.0 package another master (e.g. libcosim) can run")
    p.add_argument("out", nargs="?", default="results/mr_cosim_benchmark.ssp", help="output .ssp (default: %(default)s)")
    p.add_argument("--scenario", help="scenario file (default: the default benchmark)")
    p.add_argument("--fmus", type=Path, help="folder with prebuilt FMUs (default: build them)")
    p.set_defaults(func=cmd_ssp)

    p = sub.add_parser("ensemble", help="Monte Carlo study on Dask: every strategy on sampled plants and motions")
    p.add_argument("spec", help="ensemble spec (TOML), or a shipped one by name: default")
    p.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786 "
                   "(default: a local cluster)")
    p.add_argument("--workers", type=int, help="workers of the local cluster (default: one per core)")
    p.add_argument("--out", help="output folder (default: results/ensemble_<name>); a rerun resumes")
    p.add_argument("--fmus", type=Path, help="folder with prebuilt FMUs (default: build them)")
    p.add_argument("--backend", choices=("auto",) + BACKEND_CHOICES,
                   help="override the spec's backend (default: the spec's; 'auto': compiled where a C compiler "
                        "is found, else fmu)")
    p.set_defaults(func=cmd_ensemble)

    p = sub.add_parser("tune", help="design study: every strategy tuned by differential evolution with equal "
                                    "budgets, chosen on validation motions, judged on test motions")
    p.add_argument("spec", help="study spec (TOML), or a shipped one by name: default")
    p.add_argument("--budget", type=int, help="evaluations per strategy (default: the spec's)")
    p.add_argument("--out", help="output folder (default: results/tune_<name>); a rerun resumes")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, help="workers of the local cluster (default: one per core; 1: in-process)")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("identify", help="identify a damper (LuGre or Bouc-Wen) from measured data (CSV); write "
                                        "its parameters, a scenario damper section and the controller's initial "
                                        "estimates (docs/identify.md)")
    p.add_argument("data", help="CSV file with a header row: time, displacement, (velocity), voltage, force")
    p.add_argument("--model", required=True, choices=("lugre", "bouc-wen"), help="the damper model to fit")
    p.add_argument("--out", help="output folder (default: results/identify_<data file name>)")
    p.add_argument("--train-until", type=_train_until, metavar="T",
                   help="fit on t < T [s, the file's time axis], score the rest (default: the first 70 %%)")
    p.add_argument("--columns", metavar="MAP",
                   help="signal=column[:unit],...: time=t,displacement=D:cm,velocity=V:cm/s,voltage=Y:V,force=F:N "
                        "(units m, cm, mm; m/s, cm/s, mm/s; V; N, kN; time s or ms; no velocity: derived from the "
                        "displacement). Default: columns named time, displacement, velocity, voltage, force in SI")
    p.set_defaults(func=cmd_identify)
    return parser


def main(argv=None) -> int:
    """The ``mr-cosim`` command: parse, run, report a user error in one line.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status (2 for a ValueError, OSError or RuntimeError).
    """
    args = make_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"mr-cosim {args.command}: {exc}", file=sys.stderr)
        return 2


def command() -> None:
    """The console entry point ``mr-cosim``: :func:`main`, then the process ends with its status.

    OpenSees prints "Process 0 Terminating" when the process ends (openseespy 3.7, whatever its
    log settings); after a command that loaded it, the process's standard output and error are
    closed to further writes first, so that the command's own output (and a one-line error) is
    all it prints.
    """
    status = main()
    if "openseespy.opensees" in sys.modules:
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    command()
