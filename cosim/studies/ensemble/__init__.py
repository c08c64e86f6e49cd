"""Monte Carlo ensembles on Dask: how robust is each strategy when the models are wrong?

``mr-cosim ensemble SPEC.toml`` runs many *samples*. A sample is one sampled plant (story
masses, stiffnesses and damping of a shear frame scattered around the nominal structure; for a
building given by its matrices, M, K and C scaled floor by floor, ``A' = D A D`` with ``D =
diag(sqrt(f_i))``, which keeps them symmetric and definite; for an OpenSees model, the
parameters of its script, ``[structure.opensees_parameters]``; the plant damper's parameters
scattered around their preset) and one sampled ground motion, and it
is run for every strategy of the spec: on the compiled closed loop (a chunk of samples per Dask
task, one batch call each) or through the three FMUs (a sample per task), as ``backend`` says.
The controllers keep their nominal model (the base scenario's structure, the LuGre fit of the
damper; the sample's ``[controller.parameters]`` pin the ``nominal.*`` matrices): only the plant changes, so the ensemble measures what each strategy loses when its model is
wrong. Every strategy sees the identical samples (paired comparison).

Determinism: sample ``i`` draws everything from ``numpy.random.default_rng([seed, i])`` in a
fixed order (structure factors, damper factors, motion), so its results do not depend on which
worker ran it, in which order, or whether Dask ran it at all (:func:`run_serial` is the plain
loop; the test compares the two bit for bit).

Spec file (TOML, every key below; unknown keys and bad values are one-line
:class:`EnsembleError` naming the file and the key, raised before any work)::

    name = "default"            # the output's name (default: the file's stem)
    samples = 32                # number of samples (>= 1)
    seed = 2026                 # master seed (integer >= 0)
    strategies = ["uncontrolled", "adaptive"]   # keys of experiments.COMPARE_CASES;
                                # "uncontrolled" is always run (the J criteria need it)
    scenario = "default"        # base scenario: shipped name or path relative to this file
    duration_s = 0.0            # > 0: simulate only this long; 0: the whole motion
    backend = "auto"            # "compiled" (the C closed loop), "fmu" (the FMUs), "direct";
                                # "auto": compiled where a C compiler is found, else fmu

    [structure]                 # relative scatter of every story's parameters (0: none)
    distribution = "uniform"    # "uniform": factor 1 + r U(-1, 1), r < 1;
                                # "lognormal": mean 1, coefficient of variation r
    masses = 0.3
    stiffnesses = 0.3
    damping = 0.3
    [structure.opensees_parameters]  # an OpenSees base scenario (opensees_script; then none of
    yield_stress_scale = 0.2    # the three above): relative scatter of a script parameter, one
                                # factor per sample (a list: every entry times it), around the
                                # value the base scenario's [structure.opensees_parameters] gives

    [damper]
    plant = "spencer1997"       # the plant damper preset: "spencer1997" (Bouc-Wen: model
                                # mismatch with the controller's LuGre model) or
                                # "lugre_fit_spencer" (LuGre: the matched case)
    distribution = "uniform"    # as for [structure]
    [damper.scatter]            # relative scatter per parameter, short MRDamper names:
    c0a = 0.2                   # Bouc-Wen c0a c0b k0 c1a c1b k1 x0 alpha_a alpha_b gamma beta
                                # A n eta; LuGre sigma_a sigma_0 sigma_1 sigma_2 sigma_b a0

    [[motion]]                  # one table per motion family; sample i uses family i mod n
    label = "El Centro"         # name in the summary
    source = "elcentro"         # "elcentro", "elcentro-peer", "at2", "csv" (records),
                                # "band-limited", "kanai-tajimi" (seeded random motions) or
                                # "rezaeian-dk" (seeded stochastic earthquakes, scaled like records)
    amplitude_scale = [0.7, 1.3]  # records and "rezaeian-dk": uniform range (or one number)
    time_scale = 0.2            # records and "rezaeian-dk" (default 0.2, the benchmark's compression)
    path = ""                   # "at2" / "csv": relative to this file; units = "g" for csv
    rms_m_per_s2 = [0.3, 0.7]   # random motions: uniform range (or one number); its seed is
    duration_s = 10.0           #   drawn from the sample's generator
    dt_s = 0.001
    f_low_hz = 0.5              # band-limited
    f_high_hz = 30.0
    omega_g_rad_per_s = 94.2    # Kanai-Tajimi
    zeta_g = 0.6
    arias_m_per_s = 1.0         # "rezaeian-dk", as in a scenario (also duration_s, dt_s: these defaults
    d5_95_s = 15.0              #   need duration_s >= 19.8 s; its seed is drawn from the sample's generator)
    t_mid_s = 10.0
    f_mid_hz = 5.0
    f_slope_hz_per_s = -0.1
    zeta_f = 0.3
    f_c_hz = 0.2

Output (``--out DIR``, default ``results/ensemble_<name>``): ``samples.jsonl``, its first line
a header with the spec, its hash (spec + FMU package hash) and the versions, then one JSON line
per finished sample (all its strategies), appended with flush + fsync as each sample finishes:
an interrupted run loses nothing already written and a rerun skips what is done. A different
spec (or FMU code) in the same folder is an error, never a silent mix. Once every sample is
done: ``summary.csv`` (long format), ``summary.md``, ``boxplot_peak_accel.png``,
``boxplot_rms_accel.png``.

Dask: default a ``LocalCluster`` of ``n_workers`` = cores, one thread each, processes (the FMUs
hold the GIL); ``scheduler="tcp://host:port"`` uses an existing cluster (its workers need this
package installed). The client builds the FMUs once and sends their bytes in a worker plugin;
each worker process unpacks them once, when it joins (a restarted worker too), into a temporary
folder (:func:`_worker_fmus`), not per task.
"""

__all__ = [
    "connect",
    "RESULTS_FILE",
    "EnsembleError",
    "EnsembleSpec",
    "MotionFamily",
    "load_spec",
    "read_results",
    "run_ensemble",
    "run_sample",
    "run_samples",
    "run_serial",
    "sample_parameters",
    "sample_scenarios",
    "shipped_specs",
    "summarise",
    "write_summary",
]

from .spec import (  # noqa: F401
    DISTRIBUTIONS,
    ENSEMBLE_BACKENDS,
    EnsembleError,
    EnsembleSpec,
    MotionFamily,
    PLANTS,
    RANDOM_SOURCES,
    RECORD_SOURCES,
    RESULTS_FILE,
    STRATEGY_KEYS,
    load_spec,
    shipped_specs,
    spec_from_dict,
)
from .sampling import sample_parameters, sample_scenarios  # noqa: F401
from .samples import chunks, run_sample, run_samples, run_serial  # noqa: F401
from .results_file import append_jsonl, read_jsonl, read_results  # noqa: F401
from .run import connect, run_ensemble  # noqa: F401
from .summary import PERCENTILES, boxplots, summarise, write_summary  # noqa: F401
