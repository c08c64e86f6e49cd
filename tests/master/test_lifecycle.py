"""Life cycle, determinism and long runs of the full closed loop (structure, damper, controller).

Independent references used here:

* the master's own run (``CoSimulation.run``) against a written-out Gauss-Seidel loop over
  :class:`~cosim.master.FmuUnit` objects (:class:`ClosedLoop`): the loop is checked equal to the
  master bit for bit first, then used where the master has no API (state save/restore in the
  middle of a run, fmi2Reset, two systems stepped interleaved);
* a run without rollback / reset / interleaving is the reference of the run with it (the
  property is "same bits", so every comparison is ``==``, no tolerance);
* separate processes (``python -m cosim run``) for determinism;
* the controller's own projection bounds (its parameters, read back through FMI) and ``v_max``
  for the long noisy run; the recorded arrays' measured size for the memory bound.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract

from cosim.studies import experiments
from cosim.scenarios import scenario as sc
from cosim.scenarios.ground_motions import band_limited_white_noise, elcentro
from cosim.master import CoSimulation, FmuUnit
from fmus.structure import shear_frame_models as sfm

H = 1e-3
CLOSED_LOOP = {"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"}
STRATEGY_ADAPTIVE, STRATEGY_CLIPPED_OPTIMAL = 2, 3
N_STORIES = 3
DAMPER_NAMES = ("sigma_a", "sigma_0", "a0", "sigma_2", "sigma_b")


@pytest.fixture(scope="module")
def quake():
    """The default benchmark excitation: El Centro 1940 NS compressed five times in time."""
    return elcentro().scaled(time_scale=0.2)


def need(fmu_paths):
    for m in CLOSED_LOOP.values():
        if m not in fmu_paths:
            pytest.skip(f"{m}.fmu is not built by this version")
    return {m: fmu_paths[m] for m in CLOSED_LOOP.values()}


def heavier_structure(factor=1.2):
    """ShearFrame parameters with every floor mass (the diagonal of its default, diagonal, mass matrix)
    times ``factor``."""
    masses = sfm.default_matrices(N_STORIES).M.diagonal().tolist()
    return {f"mass_matrix[{i},{i}]": factor * m for i, m in enumerate(masses, start=1)}


SYSTEM_A = {"controller": {"strategy": STRATEGY_ADAPTIVE}}
SYSTEM_B = {"structure": heavier_structure(1.2), "controller": {"strategy": STRATEGY_CLIPPED_OPTIMAL}}


def ground_samples(quake, n_steps):
    return [float(x) for x in quake.at(np.arange(n_steps + 1) * H)]


def master_run(paths, params, quake, n_steps, record):
    sim = CoSimulation(CLOSED_LOOP, ground=quake, parameters=params, fmu_paths=paths)
    return sim.run(n_steps * H, record=record).data


# ---------------------------------------------------------------------------------------------
# The master's Gauss-Seidel step for the benchmark closed loop, written out
# ---------------------------------------------------------------------------------------------
class ClosedLoop:
    """Structure, damper and controller FMUs stepped with the master's Gauss-Seidel semantics
    (cosim/master/simulation.py, class CoSimulation, Notes, "Orders"), one communication point per :meth:`step`.

    At ``t_k``: structure x1, v1 -> damper; damper force -> structure; absolute accelerations,
    ground, force, x1, x2, v1, v2 -> controller (at k = 0 also controller voltage -> damper, as
    the master); controller doStep; voltage -> damper; force -> structure; record the outputs of
    every instance; structure and damper doStep (not after the last point).
    ``paths`` may be extracted FMU folders (then instances share one loaded library).
    """

    def __init__(self, paths, params, ground, tag=""):
        self.ground = ground
        self.params = params
        self.units = {inst: FmuUnit(paths[model], inst + tag) for inst, model in CLOSED_LOOP.items()}
        s, d, c = (self.units[i] for i in ("structure", "damper", "controller"))
        self.record_names = [f"{i}.{v}" for i, u in self.units.items()
                             for v, var in u.variables.items() if var.causality == "output"]
        self.readers = [u.reader([v for v, var in u.variables.items() if var.causality == "output"])
                        for u in self.units.values()]
        self.s_kin = s.reader(["displacement[1]", "velocity[1]", "displacement[2]", "velocity[2]"])
        self.s_acc = s.reader([f"absolute_acceleration[{i}]" for i in range(1, N_STORIES + 1)])
        self.s_ground = s.writer(["ground_acceleration"])
        self.s_force = s.writer(["damper_force[1]"])
        self.d_kin = d.writer(["displacement", "velocity"])
        self.d_volt = d.writer(["voltage"])
        self.d_force = d.reader(["force"])
        self.c_in = c.writer(["ground_acceleration", "damper_force", "displacement[1]", "displacement[2]",
                              "velocity[1]", "velocity[2]"]
                             + [f"absolute_acceleration[{i}]" for i in range(1, N_STORIES + 1)])
        self.c_volt = c.reader(["voltage"])
        self.c_step, self.s_step, self.d_step = c.stepper(), s.stepper(), d.stepper()
        self.initialize()

    def initialize(self):
        for inst, u in self.units.items():
            u.enter_initialization(0.0, self.params.get(inst))
        for u in self.units.values():
            u.exit_initialization()

    def step(self, k, last):
        t = k * H
        ag = self.ground[k]
        x1, v1, x2, v2 = self.s_kin()
        self.s_ground((ag,))
        self.d_kin((x1, v1))
        if k == 0:
            self.d_volt(self.c_volt())
        (f,) = self.d_force()
        self.s_force((f,))
        self.c_in([ag, f, x1, x2, v1, v2] + self.s_acc())
        self.c_step(t, H)
        self.d_volt(self.c_volt())
        self.s_force(self.d_force())
        row = [x for rd in self.readers for x in rd()]
        if not last:
            self.s_step(t, H)
            self.d_step(t, H)
        return row

    def run(self, k0, k1, n_steps):
        return [self.step(k, k == n_steps) for k in range(k0, k1)]

    # FMI life cycle on all three instances
    def get_states(self):
        return [u.inst.fmu.getFMUstate() for u in self.units.values()]

    def set_states(self, states):
        for u, st in zip(self.units.values(), states):
            u.inst.fmu.setFMUstate(st)

    def free_states(self, states):
        for u, st in zip(self.units.values(), states):
            u.inst.fmu.freeFMUstate(st)

    def parameters(self):
        """Every Real and Integer parameter of every instance, read through FMI."""
        return {i: u.reader([v for v, var in u.variables.items()
                             if var.causality == "parameter" and var.type in ("Real", "Integer")])()
                for i, u in self.units.items()}

    def reset(self):
        """fmi2Reset of every instance (back to the state after fmi2Instantiate)."""
        for u in self.units.values():
            u.inst.fmu.reset()

    def free(self):
        for u in self.units.values():
            u.free()


def test_written_out_loop_equals_the_master(fmu_paths, quake):
    """The reference of every test below: the loop written out here gives the master's bits
    (so a difference later is the FMI life cycle's, not the loop's)."""
    paths = need(fmu_paths)
    n = 800
    loop = ClosedLoop(paths, SYSTEM_A, ground_samples(quake, n))
    try:
        rows = np.array(loop.run(0, n + 1, n))
        names = loop.record_names
    finally:
        loop.free()
    ref = master_run(paths, SYSTEM_A, quake, n, names)
    assert np.max(np.abs(ref[:, names.index("controller.voltage")])) > 0.0  # the loop is closed
    assert rows.shape == ref.shape and np.array_equal(rows, ref)


# ---------------------------------------------------------------------------------------------
# 1. FMU state save / restore and reset
# ---------------------------------------------------------------------------------------------
def test_rollback_and_reset_reproduce_the_run_bit_for_bit(fmu_paths, quake):
    """Get the state of all three instances at step k = 500 (strong motion, adaptation
    running), run m = 300 steps, restore, rerun the same 300 steps, continue to n = 1200: every
    recorded value equals the run without rollback (the master's). Then fmi2Reset every
    instance: the parameters read back are those of a fresh instance (the +10 % masses are
    gone); initialise with the same parameters and rerun from t = 0: equal again. The saved
    states are freed (fmi2FreeFMUstate)."""
    paths = need(fmu_paths)
    n, k, m = 1200, 500, 300
    params = {"structure": heavier_structure(1.1), "controller": {"strategy": STRATEGY_ADAPTIVE}}
    fresh = ClosedLoop.__new__(ClosedLoop)  # instantiated only: the reference of fmi2Reset
    fresh.units = {inst: FmuUnit(paths[model], inst + "_fresh") for inst, model in CLOSED_LOOP.items()}
    try:
        fresh_params = fresh.parameters()
    finally:
        fresh.free()
    loop = ClosedLoop(paths, params, ground_samples(quake, n))
    try:
        names = loop.record_names
        before = loop.run(0, k, n)
        states = loop.get_states()
        try:
            first = loop.run(k, k + m, n)
            loop.set_states(states)
            again = loop.run(k, k + m, n)
        finally:
            loop.free_states(states)
        after = loop.run(k + m, n + 1, n)
        rolled = np.array(before + again + after)
        set_params = loop.parameters()
        loop.reset()
        reset_params = loop.parameters()
        loop.initialize()
        rerun = np.array(loop.run(0, n + 1, n))
    finally:
        loop.free()
    ref = master_run(paths, params, quake, n, names)
    assert set_params["structure"] != fresh_params["structure"]  # the parameters were set
    assert reset_params == fresh_params
    # the rolled-back window is not trivial: the estimates and the voltage move in it
    est = [names.index(f"controller.damper_estimate.{p}") for p in DAMPER_NAMES]
    assert np.any(ref[k + m, est] != ref[k, est])
    assert np.ptp(ref[k:k + m, names.index("controller.voltage")]) > 0.0
    assert np.array_equal(np.array(first), np.array(again))
    assert np.array_equal(rolled, ref)
    assert np.array_equal(rerun, ref)


# ---------------------------------------------------------------------------------------------
# 2. Several instances of each FMU in one process
# ---------------------------------------------------------------------------------------------
def test_two_closed_loops_stepped_interleaved_are_independent(fmu_paths, quake, tmp_path):
    """System A (adaptive, default structure) and system B (clipped-optimal, masses +20 %),
    six instances in one process, two of each FMU from ONE extracted folder (one loaded
    library per FMU, two components each), stepped alternately (step k of A, step k of B,
    ...): each equals its own run alone through the master, bit for bit."""
    paths = need(fmu_paths)
    n = 1000
    dirs = {m: Path(extract(str(p), unzipdir=str(tmp_path / m))) for m, p in paths.items()}
    g = ground_samples(quake, n)
    a = b = None
    rows_a, rows_b = [], []
    try:
        a = ClosedLoop(dirs, SYSTEM_A, g, tag="_A")
        b = ClosedLoop(dirs, SYSTEM_B, g, tag="_B")
        for k in range(n + 1):
            rows_a.append(a.step(k, k == n))
            rows_b.append(b.step(k, k == n))
        names = a.record_names
    finally:
        for loop in (a, b):
            if loop is not None:
                loop.free()
    ref_a = master_run(paths, SYSTEM_A, quake, n, names)
    ref_b = master_run(paths, SYSTEM_B, quake, n, names)
    assert not np.array_equal(ref_a, ref_b)  # the two systems really differ
    assert np.array_equal(np.array(rows_a), ref_a)
    assert np.array_equal(np.array(rows_b), ref_b)


# ---------------------------------------------------------------------------------------------
# 3. Determinism across processes
# ---------------------------------------------------------------------------------------------
def test_same_scenario_and_seed_give_the_same_csv_in_separate_processes(fmu_paths, fmu_dir, tmp_path):
    """`python -m cosim run` twice, in two processes, on a band-limited random motion with a
    fixed seed: the CSVs are equal byte for byte, and equal to the CSV written by this process;
    another seed gives another CSV (the seed is used)."""
    need(fmu_paths)
    scen = tmp_path / "rnd.toml"
    scen.write_text('[simulation]\nduration_s = 1.5\n'
                    '[ground_motion]\nsource = "band-limited"\nduration_s = 1.5\nrms_m_per_s2 = 1.0\nseed = 11\n',
                    encoding="utf-8")
    csvs = []
    for i in range(2):
        out = tmp_path / f"run{i}"
        proc = subprocess.run([sys.executable, "-m", "cosim", "run", str(scen), "--out", str(out),
                               "--fmus", str(fmu_dir), "--format", "csv"], capture_output=True, text=True, timeout=300, check=False)
        assert proc.returncode == 0, proc.stderr
        csvs.append((out / "rnd.csv").read_bytes())
    s = sc.load(scen)
    result, _ = experiments.run_scenario(s, fmu_paths)
    here = result.write_csv(tmp_path / "here.csv").read_bytes()
    other, _ = experiments.run_scenario(s.replace(ground_motion={"seed": 12}), fmu_paths)
    assert len(csvs[0]) > 100_000  # 1501 rows of 36 columns
    assert csvs[0] == csvs[1]
    assert here == csvs[0]
    assert other.write_csv(tmp_path / "other.csv").read_bytes() != here


# ---------------------------------------------------------------------------------------------
# 4. Long noisy runs
# ---------------------------------------------------------------------------------------------
#: Sensor noise on every controller input: (rms, seed), rms a few % of the signal's peak under
#: the compressed El Centro (floor-1 drift ~ 5 mm, velocity ~ 0.1 m/s, accel ~ 5 m/s^2, force ~ 1 kN)
CONTROLLER_NOISE = {
    "controller.displacement[1]": (1e-4, 101), "controller.displacement[2]": (1e-4, 102),
    "controller.velocity[1]": (3e-3, 103), "controller.velocity[2]": (3e-3, 104),
    "controller.ground_acceleration": (0.1, 105), "controller.damper_force": (20.0, 106),
    **{f"controller.absolute_acceleration[{i}]": (0.1, 106 + i) for i in range(1, N_STORIES + 1)},
}


def test_input_noise_is_added_to_the_transferred_value_only(fmu_paths, quake):
    """input_noise: the controller sees value + n_k, n the band-limited noise of the given
    (rms, seed) on the grid (ground_motions.band_limited_white_noise, independent call here);
    the damper, fed by the same output, sees the clean value."""
    sim = CoSimulation(CLOSED_LOOP, ground=quake, backend="direct",
                       input_noise={"controller.velocity[1]": (0.01, 3)})
    r = sim.run(1.0, record=["controller.velocity[1]", "structure.velocity[1]", "damper.velocity"])
    want = band_limited_white_noise(1.0, H, 0.0, 100.0, 0.01, 3).at(r.time)
    got = r["controller.velocity[1]"] - r["structure.velocity[1]"]
    # (v + n) - v differs from n by the rounding of the sum: <= ulp(|v| + |n|) <= 1e-16 here
    assert np.max(np.abs(got - want)) <= 1e-15
    assert np.array_equal(r["damper.velocity"], r["structure.velocity[1]"])
    with pytest.raises(ValueError, match="not the target of a connection"):
        CoSimulation(CLOSED_LOOP, backend="direct", input_noise={"structure.velocity[1]": (0.01, 3)})
    with pytest.raises(ValueError, match="seed"):
        CoSimulation(CLOSED_LOOP, backend="direct", input_noise={"controller.velocity[1]": (0.01, -1)})


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
def test_noisy_run_direct_backend_equals_fmu_backend_bit_for_bit(fmu_paths, quake, order):
    """The licence to use the direct backend for the long noisy run: on 1.5 s with noise on
    every controller input, every recorded column of both backends is identical."""
    paths = need(fmu_paths)
    runs = [CoSimulation(CLOSED_LOOP, ground=quake, backend=b, fmu_paths=paths, order=order,
                         input_noise=CONTROLLER_NOISE).run(1.5) for b in ("fmu", "direct")]
    assert runs[0].columns == runs[1].columns
    assert np.array_equal(runs[0].data, runs[1].data)


def repeated_record(quake, times):
    """The compressed record played back to back: a(t) = a_record(t mod T) on the grid."""
    period_steps = round(quake.duration_s / H)
    base = quake.at(np.arange(period_steps) * H)
    return base[np.arange(times * period_steps + 1) % period_steps]


@pytest.mark.slow
def test_ten_el_centro_lengths_with_sensor_noise_stay_bounded(quake):
    """62.4 s (the compressed record ten times back to back), noise on every controller input,
    adaptive strategy, direct backend (bit-identical to the FMU backend, test above): every
    estimate stays within its projection bounds (the controller's parameters, recorded), the
    voltage in [0, v_max], no NaN or inf in any column."""
    g = repeated_record(quake, 10)
    n = g.size - 1
    est = [f"controller.damper_estimate.{p}" for p in DAMPER_NAMES] + \
          [f"controller.structure_estimate[{i}]" for i in range(1, 8)]
    lower = [f"controller.damper_lower.{p}" for p in DAMPER_NAMES] + \
            [f"controller.structure_lower[{i}]" for i in range(1, 8)]
    upper = [e.replace("lower", "upper") for e in lower]
    sim = CoSimulation(CLOSED_LOOP, ground=g, backend="direct", input_noise=CONTROLLER_NOISE)
    r = sim.run(n * H)
    bounds = CoSimulation(CLOSED_LOOP, backend="direct").run(0.0, record=lower + upper + ["controller.v_max"])
    assert r.info["n_steps"] == 62360 and len(r) == n + 1
    assert np.all(np.isfinite(r.data))
    v_max = bounds["controller.v_max"][0]
    volt = r["controller.voltage"]
    assert np.all((volt >= 0.0) & (volt <= v_max)) and np.max(volt) > 0.0
    for e, lo, hi in zip(est, lower, upper):
        x, lo_v, hi_v = r[e], bounds[lo][0], bounds[hi][0]
        # 1e-14 relative slack: the projection acts in scaled coordinates, so a clamped estimate
        # is the bound times a scale divided by it again, a few ulp off (sigma_2 at its lower
        # bound: 2.2e-15 below, also without noise and from t = 0); a real escape is >> 1e-14
        slack_lo, slack_hi = 1e-14 * abs(lo_v), 1e-14 * abs(hi_v)
        assert np.all((x >= lo_v - slack_lo) & (x <= hi_v + slack_hi)), e
    # the run is not trivially quiet: the structure moves in the tenth repetition too
    last = r.time > 0.9 * r.time[-1]
    assert np.max(np.abs(r["structure.displacement[1]"][last])) > 1e-3


# ---------------------------------------------------------------------------------------------
# 5. Memory over 100 000 steps through the FMUs
# ---------------------------------------------------------------------------------------------
def rss_bytes() -> int:
    """Resident set size of this process now [bytes] (Linux /proc/self/status, VmRSS in kB)."""
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs Linux /proc")
def test_100k_fmu_steps_do_not_grow_the_process(fmu_paths, quake):
    """100 000 steps (100 s: the compressed record played 17 times) of the closed loop through
    the three FMUs, every output recorded every 100th step. RSS is read at every progress call
    (every 1000 steps). Between step 20 000 and step 100 000 the only thing allowed to grow is
    the recorded rows (an array.array of doubles: 800 rows x 35 columns x 8 B = 0.22 MB, plus
    its over-allocation, < 2x), so the bound is that plus 4 MB of allocator noise (malloc
    arenas, Python free lists): a leak of a few hundred bytes per step (a log message, a
    ctypes array, a Python float kept per step) would show as >= 16 MB over 80 000 steps."""
    paths = need(fmu_paths)
    g = repeated_record(quake, 17)[:100_001]
    rss = {}

    def progress(k, n):
        rss[k] = rss_bytes()

    sim = CoSimulation(CLOSED_LOOP, ground=g, parameters=SYSTEM_A, fmu_paths=paths)
    r = sim.run(100_000 * H, decimation=100, progress=progress)
    rows_bytes_after_20k = (len(r) - 201) * len(r.columns) * 8
    growth = rss[100_000] - rss[20_000]
    print(f"RSS at 20k {rss[20_000] / 2**20:.1f} MiB, at 100k {rss[100_000] / 2**20:.1f} MiB, "
          f"growth {growth / 2**20:.2f} MiB, rows {rows_bytes_after_20k / 2**20:.2f} MiB, "
          f"{r.info['wall_time_per_step_us']:.0f} us/step, log messages {len(sim.last_units[0].shared_log)}")
    assert len(r) == 1001 and np.all(np.isfinite(r.data))
    assert growth <= 2 * rows_bytes_after_20k + 4 * 2**20
