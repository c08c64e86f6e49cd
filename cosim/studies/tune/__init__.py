"""Design studies: every strategy tuned by one optimizer on equal terms, judged on held-out motions.

``mr-cosim tune SPEC [--budget N] [--out DIR] [--scheduler ADDR] [--workers N]`` tunes each
strategy of a study spec with the same optimizer and the same number of evaluations, then
chooses each strategy's design by its score on validation motions and reports it, beside the
shipped defaults, on training, validation and test motions.

The optimizer: ``scipy.optimize.differential_evolution`` (well kept, derivative-free, global,
bounded, seeded; it takes a whole population per generation, which is what a batch of compiled
closed-loop runs wants: ``vectorized=True`` hands each generation to :func:`Evaluator`, which
runs it in chunks on Dask or in-process). Every design is tuned from each of the spec's
``seeds`` (at least one; the shipped study has five) with the same population size ``P`` and
the same number of generations, ``budget // P - 1``, so exactly ``P * (budget // P)``
evaluations per seed (an initial Latin hypercube of ``P`` points, seeded; no polishing step and
no early stop: scipy stops a run whose population energies have a standard deviation of at most
``atol + tol * |mean|``, which with ``tol = atol = 0`` still stops a population that has
collapsed to one score, so ``atol = -inf`` here; the count is asserted and recorded per seed).
Parameters spanning decades are searched in log10 coordinates.

One evaluation = one parameter set of one strategy on every training motion, scored by
:mod:`cosim.studies.design` (``objective = "peak+rms"``, the default: the mean over motions of (mean
over floors of peak / uncontrolled peak + mean over floors of RMS / uncontrolled RMS) / 2;
``"peak"`` or ``"rms"`` alone). An optional constraint ``max_peak_force_N``: a design whose peak
damper force exceeds it on a training motion scores ``PENALTY`` plus the relative excess; so
does an adaptive design whose damper estimates do not settle on ``settle_motion``
(:func:`cosim.studies.design.identification_diagnostics`: total variation of log10(estimate) per second
after 2 s above ``max_variation_per_s``, or at a projection bound more than ``max_time_at_bound``
of the time), or that misses the targets on ``target_motion`` (a [[train]] label: J2, the peak
floor acceleration over the uncontrolled one, above ``max_J2``, or the mean over floors of the RMS
ratio above ``max_rms_ratio``). These adaptive-only constraints can only handicap the adaptive
designs against the others, never favour them. A run that fails (e.g. a parameter set the
controller refuses) scores ``PENALTY`` + 1. A motion's ``window_s`` runs it for that long (a
record's free vibration after its end counted).

Guard against over-fitting: the optimizer sees only the training motions. The validation
motions choose among the defaults and the best training design at ``candidates`` evenly spaced
points of each seed's optimization (early stopping, :func:`candidates`), over all seeds, among
those of them that meet the training constraints where any does: that is the design shipped.
Each seed's own choice (by validation among its checkpoints) is scored on the test motions too:
the spread over seeds of the training, validation and test scores. The test motions and the
ensemble are scored only for these choices and the defaults, and no choice looks at them.

Independent sets (:mod:`cosim.scenarios.motion_sets`): the training, validation and test motions share no
record (no station and component, no seed of a synthetic motion in two sets, none twice in one
set), and the ensemble draws no training or validation motion; a spec that breaks this is a
one-line :class:`StudyError` naming the file, the sets and the shared record.

Verdicts (:mod:`cosim.studies.paired`): the tuned ``adaptive`` design against every other tuned design,
on the test motions and on the ensemble samples: per case the difference of the objective
(adaptive minus other), its mean, a seeded bootstrap 95 % interval, the adaptive design's wins
and the Wilcoxon signed-rank p-value; beside them the mean peak damper force and the mean peak
inter-story drift of both.

Output (``--out DIR``, default ``results/tune_<name>``): ``evaluations.jsonl`` (a header with the
spec and its hash, then one line per evaluation, appended and fsynced as they finish; a rerun of
the same spec replays the optimizer from these lines without re-running them and goes on, so an
interrupted study resumes to the result of an uninterrupted one; another spec in the same folder
is refused), ``best_parameters.toml`` (one table per design keyed by MRController.fmu
parameter names: paste one into a scenario's ``[controller.parameters]``), ``summary.md`` and
``summary.json`` (default against tuned, per phase and per motion; on the ensemble the median
and the 5 and 95 % percentiles of the per-sample objective; ``designs``: the seeds and the
evaluations per seed of each design; ``motions``: the motion labels of each set; ``records``:
the record each motion is; ``comparisons``: the paired verdicts), ``convergence.png`` and
``force.png`` (the objective against the peak damper force on each test motion, per design).

Spec file (TOML; unknown keys and bad values are one-line :class:`StudyError` naming the file
and the key, before anything is written)::

    name = "default"
    seeds = [1, 2, 3, 4, 5]     # the optimizer's seeds: each design is tuned once from each
    budget = 1200               # evaluations per design and seed (--budget overrides)
    population = 40             # the optimizer's population, the same for every strategy
    candidates = 5              # checkpoints of each seed's optimization scored on the validation motions
    scenario = "default"        # base scenario (shipped name or path); backend "compiled" is used
                                # ("direct" for an OpenSees structure: cosim.scenarios.scenario.fastest_backend)
    controller_defaults = "shipped"   # or "hand-tuned": the reference design (see CONTROLLER_DEFAULTS)
    objective = "peak+rms"      # or "peak", "rms"
    max_peak_force_N = 0.0      # > 0: the constraint above
    settle_motion = ""          # a [[train]] label: there the estimates of every adaptive design
    max_variation_per_s = 0.0   #   must settle: total variation of log10(estimate) per second after
    max_time_at_bound = 0.0     #   2 s at most this (> 0), at a projection bound at most this fraction
    target_motion = ""          # a [[train]] label: there every adaptive design must reach
    max_J2 = 0.0                #   J2 at most this (> 0) and the mean RMS ratio over floors at
    max_rms_ratio = 0.0         #   most this (> 0)
    strategies = ["passive", "clipped-optimal", "adaptive"]   # or labels of [designs]
    ensemble = ""               # an ensemble spec (name or path): its sampled plants and motions
    ensemble_samples = 40       #   held out too, scored like the test motions (default: its samples)

    [[train]]                   # motions: a label and [ground_motion] keys of a scenario
    label = "El Centro"
    source = "elcentro"
    [[validation]]
    ...
    [[test]]
    ...

    [designs.adaptive-frozen]   # optional: a design of its own, tuned like the strategies
    strategy = "adaptive"
    fixed = { "identification.Gamma[1]" = 0.0 }   # parameters it holds

    [space.adaptive]            # MRController.fmu parameter = [low, high, "log" or "linear"];
    "reference.omega" = [0.1, 300.0, "log"]
    "identification.Gamma[*]" = [1e-4, 1.9, "log"]   # [*]: every entry, as a factor on its default
"""

__all__ = ["StudyError", "Dimension", "StudySpec", "load_study", "study_from_dict", "shipped_studies",
           "optimize", "run_study", "candidates", "comparisons", "motion_labels", "PENALTY", "EVALUATIONS_FILE",
           "REFERENCE_DESIGN"]

from .spec import (  # noqa: F401
    CONTROLLER_DEFAULTS,
    Dimension,
    EVALUATIONS_FILE,
    OBJECTIVES,
    PENALTY,
    REFERENCE_DESIGN,
    StudyError,
    StudySpec,
    load_study,
    shipped_studies,
    study_from_dict,
)
from .scores import objective_of, parameters_of, score_of  # noqa: F401
from .optimizer import optimize  # noqa: F401
from .study import identification_report, run_study  # noqa: F401
from .summary import candidates, comparisons, motion_labels  # noqa: F401
from .report import convergence_figure, force_figure, summary_markdown, write_outputs  # noqa: F401
