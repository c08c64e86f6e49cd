"""The OpenSees structure: its accuracy against its references, the yielding frame, and its speed.

Usage: python benchmarks/bench_opensees.py [--repeats R] [--parts 12345]

Prints (every figure of docs/opensees.md comes from here):

1. the shipped elastic Dyke frame alone (El Centro 1940 NS compressed five times, 1 ms) against
   OpenSees' own transient analysis of the same script and step (Path series of the whole record,
   a plain ``analyze`` loop), and against the exact zero-order-hold solution of the published
   matrices with a prescribed damper force: the largest relative difference of any floor's peak
   and RMS absolute acceleration, for 1 and 4 analysis sub-steps;
2. the closed loop (MR damper and controller, each strategy) with ShearFrame's own matrices as an
   OpenSees model against ShearFrame (exact ZOH), direct backend: the same figures;
3. the yielding frame (dyke1996_bilinear.py): uncontrolled peak ductility per story at amplitude
   x1, x2 and x5 of the record, then every strategy at x2 and x5: peak drift, residual drift (the mean over the
   last 2 s of 3 s of rest) and peak ductility per story;
4. the ASCE 3-story building: its first three frequencies against the paper's, and uncontrolled
   under El Centro at 0.5, 1.0 and 1.5 of its amplitude: peak drift ratios and the curvature
   ductility of the member ends (against first yield, 2 Fy / (E d));
5. speed, side by side in one run (median of R): OpenSees' own analysis of the record, the unit's
   physics stepped alone, and the co-simulation of the frame alone through the direct backend.
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.linalg import expm

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import cosim  # noqa: E402
from cosim import nonlinear_criteria as nc  # noqa: E402
from cosim.scenarios.ground_motions import elcentro  # noqa: E402
from cosim.master import CoSimulation, Connection  # noqa: E402
from fmus.controller import mr_controller_laws as law  # noqa: E402
from fmus.structure import opensees_frame as osf  # noqa: E402
from fmus.structure import shear_frame_models as sfm  # noqa: E402

DATA = Path(cosim.__file__).parent / "data" / "opensees"
DYKE, BILINEAR = DATA / "dyke1996_elastic.py", DATA / "dyke1996_bilinear.py"
ASCE = DATA / "asce3_sac_la.py"
H = 1e-3
N = 3
M_PUB = 98.3 * np.eye(3)
K_PUB = 1e5 * np.array([[12.0, -6.84, 0.0], [-6.84, 13.7, -6.84], [0.0, -6.84, 6.84]])
C_PUB = np.array([[175.0, -50.0, 0.0], [-50.0, 100.0, -50.0], [0.0, -50.0, 50.0]])
YIELD_DRIFT_M = np.array([6.7e-3, 3.8e-3, 2.4e-3])
MODELS = {"structure": "OpenSeesStructure", "damper": "MRDamper", "controller": "MRController"}


def force(t):
    return 300.0 * np.sin(2 * np.pi * 3.0 * t) * np.exp(-0.2 * t)


def residual(drift):
    """Residual drift: the mean over the last 2 s of the rest after the record (11 periods of mode 1)."""
    return nc.residual_drift(np.arange(drift.shape[0]) * H, drift, 2.0)


def peak_rms_error(a, r):
    peak = np.max(np.abs(np.max(np.abs(a), axis=0) / np.max(np.abs(r), axis=0) - 1))
    rms = np.max(np.abs(np.sqrt(np.mean(a ** 2, axis=0) / np.mean(r ** 2, axis=0)) - 1))
    return peak, rms


def run_unit(script, ag, forces=None, substeps=1):
    frame = osf.OpenSeesFrame(script, substeps=substeps)
    try:
        rows = []
        for k, a in enumerate(ag):
            frame.step(a, [forces(k * H) if forces else 0.0, 0.0, 0.0], H)
            rows.append(frame.outputs([forces((k + 1) * H) if forces else 0.0, 0.0, 0.0]))
        return np.array(rows)
    finally:
        frame.close()


def opensees_alone(script, ag):
    ops = osf.import_opensees()
    ops.wipe()
    exec(compile(Path(script).read_text(), str(script), "exec"), {})
    ops.timeSeries("Path", 1, "-dt", H, "-values", *ag.tolist(), 0.0, 0.0)
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-10, 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    out = []
    for k in range(1, ag.size + 1):
        ops.analyze(1, H)
        g = ag[k] if k < ag.size else 0.0
        out.append([ops.nodeAccel(n, 1) + g for n in (1, 2, 3)])
    ops.wipe()
    return np.array(out)


def zoh(ag):
    minv = np.linalg.inv(M_PUB)
    a = np.block([[np.zeros((N, N)), np.eye(N)], [-minv @ K_PUB, -minv @ C_PUB]])
    gamma = np.array([-1.0, 0.0, 0.0])
    aug = np.zeros((2 * N + 2, 2 * N + 2))
    aug[:2 * N, :2 * N] = a
    aug[N:2 * N, 2 * N] = -1.0
    aug[N:2 * N, 2 * N + 1] = minv @ gamma
    e = expm(aug * H)
    ad, bd = e[:2 * N, :2 * N], e[:2 * N, 2 * N:]
    s, acc = np.zeros(2 * N), []
    for k, g in enumerate(ag):
        s = ad @ s + bd @ np.array([g, force(k * H)])
        acc.append(minv @ (gamma * force((k + 1) * H) - C_PUB @ s[N:] - K_PUB @ s[:N]))
    return np.array(acc)


def connections():
    C = Connection
    table = [C("ground.acceleration", "structure.ground_acceleration"),
             C("ground.acceleration", "controller.ground_acceleration"),
             C("structure.drift[1]", "damper.displacement"), C("structure.drift_velocity[1]", "damper.velocity"),
             C("damper.force", "structure.damper_force[1]"), C("damper.force", "controller.damper_force")]
    table += [C(f"structure.{v}[{i}]", f"controller.{v}[{i}]") for v in ("displacement", "velocity") for i in (1, 2)]
    table += [C(f"structure.absolute_acceleration[{i}]", f"controller.absolute_acceleration[{i}]") for i in (1, 2, 3)]
    return table + [C("controller.voltage", "damper.voltage")]


def spring_script(path, m, k, c):
    lines = ["import openseespy.opensees as ops", "ops.model('basic', '-ndm', 1, '-ndf', 1)", "ops.node(0, 0.0)",
             "ops.fix(0, 1)"]
    lines += [f"ops.node({i}, 0.0); ops.mass({i}, {float(m[i - 1, i - 1])!r})" for i in range(1, N + 1)]
    tag = 0
    for i in range(N):
        for j in range(-1, i):
            ks = float(k[i].sum() if j < 0 else -k[i, j])
            cs = float(c[i].sum() if j < 0 else -c[i, j])
            if ks or cs:
                tag += 1
                lines += [f"ops.uniaxialMaterial('Elastic', {tag}, {ks!r}, {cs!r})",
                          f"ops.element('zeroLength', {tag}, {j + 1}, {i + 1}, '-mat', {tag}, '-dir', 1)"]
    path.write_text("\n".join(lines + [f"FLOOR_NODES = list(range(1, {N + 1}))"]) + "\n")
    return path


STRATEGIES_IN_ORDER = list(law.STRATEGIES.items())  # (name, code), the law's order


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--parts", default="12345", help="which parts to run (default: all, 12345)")
    args = parser.parse_args(argv)
    quake = elcentro().scaled(time_scale=0.2)
    ag = quake.on_grid(H)
    print(f"record: {quake.name}, {ag.size} steps of {H * 1e3:g} ms")

    for part in (part1, part2, part3, part4, part5):
        if part.__name__[-1] in args.parts:
            part(args, quake, ag)


def part1(args, quake, ag):
    print("\n1. elastic Dyke frame alone: largest |relative difference| of a floor's absolute acceleration")
    unit = run_unit(DYKE, ag)[:, 6:9]
    p, r = peak_rms_error(unit, opensees_alone(DYKE, ag))
    print(f"   vs OpenSees' own transient analysis (no damper):   peak {p:.3%}  RMS {r:.3%}")
    ref = zoh(ag)
    for sub in (1, 4):
        p, r = peak_rms_error(run_unit(DYKE, ag, force, sub)[:, 6:9], ref)
        print(f"   vs exact ZOH, damper force prescribed, {sub} sub-step(s): peak {p:.3%}  RMS {r:.3%}")



def part2(args, quake, ag):
    print("\n2. closed loop against ShearFrame (its own matrices as an OpenSees model), direct backend")
    with tempfile.TemporaryDirectory() as tmp:
        # the matrices ShearFrame runs by default: the published ones (K22 = 13.7e5 N/m)
        b = sfm.default_matrices(N)
        script = spring_script(Path(tmp) / "same_matrices.py", b.M, b.K, b.C)
        # and the nearest shear frame's (K22 = 13.68e5 N/m), which this comparison once used by mistake
        fit = sfm.BuildingMatrices.from_shear_frame(sfm.default_params(N))
        fit_script = spring_script(Path(tmp) / "shear_frame_fit.py", fit.M, fit.K, fit.C)
        cols = [f"structure.absolute_acceleration[{i}]" for i in (1, 2, 3)]
        switches = {}
        for name, code in STRATEGIES_IN_ORDER:
            params = {"controller": {"strategy": code}}
            sf = CoSimulation({"structure": "ShearFrame", "damper": "MRDamper", "controller": "MRController"},
                              ground=quake, backend="direct", n_stories=N, parameters=params).run(quake.duration_s)
            r_ = np.column_stack([sf[c_] for c_ in cols])
            line = []
            for sub in (1, 4):
                got = CoSimulation(MODELS, connections(), ground=quake, backend="direct", n_stories=N,
                                   parameters=dict(params, structure={"substeps": sub}),
                                   fmu_paths={"OpenSeesStructure": script}).run(quake.duration_s)
                p, r = peak_rms_error(np.column_stack([got[c_] for c_ in cols]), r_)
                line.append(f"{sub} sub-step(s): peak {p:.3%} RMS {r:.3%}")
                if name == "clipped-optimal":
                    switches[f"same matrices, {sub} sub-step(s)"] = (got, p, r)
            print(f"   {name:30s} " + ";  ".join(line))
            if name == "clipped-optimal":
                clipped = sf
                for sub in (1, 4):
                    got = CoSimulation(MODELS, connections(), ground=quake, backend="direct", n_stories=N,
                                       parameters=dict(params, structure={"substeps": sub}),
                                       fmu_paths={"OpenSeesStructure": fit_script}).run(quake.duration_s)
                    p, r = peak_rms_error(np.column_stack([got[c_] for c_ in cols]), r_)
                    switches[f"shear-frame fit (K22 13.68e5), {sub} sub-step(s)"] = (got, p, r)
        print("   clipped-optimal: its voltage (0 or v_max) against ShearFrame's, step by step")
        v_ref = np.asarray(clipped["controller.voltage"])
        t = np.asarray(clipped.time)
        for label, (got, p, r) in switches.items():
            v = np.asarray(got["controller.voltage"])
            differ = np.flatnonzero(v != v_ref)
            first = f"first at t = {t[differ[0]]:.3f} s" if differ.size else "none"
            upto = differ[0] if differ.size else v.size
            d_ref, d = np.asarray(clipped["structure.drift[1]"])[:upto], np.asarray(got["structure.drift[1]"])[:upto]
            before = np.max(np.abs(d - d_ref)) / np.max(np.abs(d_ref))
            print(f"   {label:42s} voltage differs at {differ.size:4d} of {v.size} steps ({first}; story-1 drift "
                  f"before it within {before:.3%}); peak {p:.3%} RMS {r:.3%}")


def part3(args, quake, ag):
    print("\n3. yielding frame (dyke1996_bilinear.py), yield drift [mm]:", np.round(YIELD_DRIFT_M * 1e3, 2).tolist())
    rest = np.zeros(3000)
    for amp in (1.0, 2.0, 5.0):
        d = run_unit(BILINEAR, np.concatenate([amp * ag, rest]))[:, 9:12]
        print(f"   uncontrolled x{amp:g}: peak ductility {np.round(nc.ductility(d, YIELD_DRIFT_M), 3).tolist()}, "
              f"peak drift [mm] {np.round(np.max(np.abs(d), axis=0) * 1e3, 2).tolist()}, "
              f"residual drift [mm] {np.round(residual(d) * 1e3, 3).tolist()}")
    for amp in (2.0, 5.0):
        strong = elcentro().scaled(time_scale=0.2, amplitude_scale=amp)
        duration = strong.duration_s + 3.0
        print(f"   controlled at x{amp:g} (record then 3 s of rest), per story 1..3:")
        for name, code in STRATEGIES_IN_ORDER:
            res = CoSimulation(MODELS, connections(), ground=strong, backend="direct", n_stories=N,
                               parameters={"controller": {"strategy": code}},
                               fmu_paths={"OpenSeesStructure": BILINEAR}).run(duration)
            d = np.column_stack([res[f"structure.drift[{i}]"] for i in (1, 2, 3)])
            print(f"   {name:30s} peak drift [mm] {np.round(np.max(np.abs(d), axis=0) * 1e3, 2).tolist()}  "
                  f"residual [mm] {np.round(residual(d) * 1e3, 3).tolist()}  "
                  f"ductility {np.round(nc.ductility(d, YIELD_DRIFT_M), 3).tolist()}")



def part4(args, quake, ag):
    print("\n4. the ASCE 3-story building (asce3_sac_la.py), uncontrolled, El Centro at full time scale, 12 s, "
          "h = 10 ms, 2 sub-steps")
    ops = osf.import_opensees()
    ops.wipe()
    exec(compile(ASCE.read_text(), str(ASCE), "exec"), {})
    ops.wipeAnalysis()
    freqs = [(w2 ** 0.5) / (2 * np.pi) for w2 in ops.eigen(3)]
    ops.wipe()
    print("   frequencies [Hz] " + ", ".join(f"{f:.3f} ({f / p - 1:+.1%} of {p})" for f, p in zip(freqs, (0.99, 3.06, 5.83))))
    for amp in (0.5, 1.0, 1.5):
        frame = osf.OpenSeesFrame(ASCE, substeps=2)
        hinges = frame.script_names["HINGE_ELEMENTS"]
        peak = dict.fromkeys(hinges, 0.0)
        drift = []
        for a in amp * elcentro().on_grid(0.01, 12.0):
            frame.step(a, [0.0, 0.0, 0.0], 0.01)
            drift.append(frame.outputs([0.0, 0.0, 0.0])[9:12])
            for e in hinges:
                for section in (1, 5):
                    peak[e] = max(peak[e], abs(frame.ops.eleResponse(e, "section", section, "deformation")[1]))
        frame.close()
        mu = np.array([peak[e] / hinges[e] for e in hinges])
        ratio = np.max(np.abs(np.array(drift)), axis=0) / (13 * 12 * 0.0254)
        print(f"   x{amp:g}: peak drift ratio {np.round(ratio * 100, 2).tolist()} %, peak curvature ductility "
              f"{mu.max():.2f}, connections beyond first yield {int(np.sum(mu > 1))} of {mu.size}")



def part5(args, quake, ag):
    print(f"\n5. speed, {ag.size} steps of the elastic frame alone, median of {args.repeats} [s]")
    times = {"OpenSees alone (analyze loop)": [], "unit stepped alone": [], "co-simulation, direct backend": []}
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        opensees_alone(DYKE, ag)
        times["OpenSees alone (analyze loop)"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        run_unit(DYKE, ag)
        times["unit stepped alone"].append(time.perf_counter() - t0)
        sim = CoSimulation({"structure": "OpenSeesStructure"},
                           [Connection("ground.acceleration", "structure.ground_acceleration")], ground=quake,
                           backend="direct", n_stories=N, fmu_paths={"OpenSeesStructure": DYKE})
        t0 = time.perf_counter()
        sim.run(quake.duration_s)
        times["co-simulation, direct backend"].append(time.perf_counter() - t0)
    base = statistics.median(times["OpenSees alone (analyze loop)"])
    for label, ts in times.items():
        med = statistics.median(ts)
        print(f"   {label:32s} {med:7.3f} s   {med / base:5.1f} x OpenSees alone   RTF {quake.duration_s / med:6.1f}")


if __name__ == "__main__":
    main()
