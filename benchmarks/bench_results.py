"""Results and start-up at the loop's speed (issue 25's targets), every figure measured in this run.

Usage: python benchmarks/bench_results.py [--repeats R] [--no-hour] [--no-csv-check]

Each command is the installed ``mr-cosim`` (the ``.venv`` beside this checkout, else the one on
PATH) run as a new user would, in a fresh process, with Python's bytecode cache on (as in a
user's shell; a warm-up run fills it); its wall time is taken around the process and its peak
memory is the maximum resident set size of that process (``os.wait4``'s rusage).

1. ``mr-cosim run`` on a 600 s band-limited motion (the shipped ``random`` scenario with a 600 s
   motion), backend compiled, every output recorded at 1 ms (600 001 rows x 36 columns), default
   format: the whole command against the loop's own wall time (``wall_time_s`` in the run's
   JSON; the ratio is taken run by run), and the peak memory. Targets: ratio <= 3, <= 200 MB.
   Where the time outside the loop goes: the start-up (the 1 s run of item 2, every fixed cost of
   a run included: the interpreter, the imports, loading the compiled library, the JSON), making
   the 600 s motion (in a fresh process, timed after its imports; ``mr-cosim run`` makes it on a
   second thread while it imports what the run needs), and the rest. The same with
   ``--format csv``, for comparison.
2. A 1 s run of the same scenario (compiled): whole command, target < 1.0 s; ``mr-cosim --help``
   and ``mr-cosim run --help``, target < 0.3 s.
3. An hour of simulated time at 1 ms (3 600 001 rows, every output recorded): runs to the end;
   its peak memory beside that of making its ground motion alone (in a fresh process) and the
   600 s run's. On El Centro (the record, then zero ground motion) and on a 3600 s band-limited
   motion, whose making (FFTs of twice the record's length) is what grows with the length.
4. Its time histories against the CSV written the old way (``numpy.savetxt`` of the whole table
   of the same run held in memory, ``fmt="%.17g"``), parsed back with ``numpy.loadtxt``: equal
   bit for bit, column names included.

Medians over the repeats (the machines are shared and noisy).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def command() -> list:
    venv = ROOT / ".venv" / "bin" / "mr-cosim"
    return [str(venv)] if venv.exists() else ["mr-cosim"]


def user_env() -> dict:
    """The environment of a user's shell: bytecode caching on. (Where PYTHONDONTWRITEBYTECODE is
    set, every start compiles the project's modules from source again, which a pip-installed
    package, compiled at install, never does.)"""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def timed(args, cwd) -> tuple:
    """(wall [s], max RSS [MB]) of one command in a fresh process.

    Linux counts in a child's peak the memory of its parent when it was forked, so this process
    imports nothing heavy before the last measurement (the CSV check runs last)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(command() + args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=user_env())
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    out, err = proc.stdout.read(), proc.stderr.read()
    proc.stdout.close()
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"mr-cosim {' '.join(args)}: exit {proc.returncode}\n{err.decode()}")
    return wall, usage.ru_maxrss / 1024.0  # Linux: kilobytes


def scenario_file(folder: Path, name: str, duration_s: float) -> Path:
    text = (ROOT / "cosim" / "data" / "scenarios" / "random.toml").read_text(encoding="utf-8")
    lines = []
    for line in text.splitlines():
        if line.startswith("name ="):
            line = f'name = "{name}"'
        elif line.startswith("duration_s ="):  # the motion's; the run lasts as long as its motion
            line = f"duration_s = {duration_s!r}"
        lines.append(line)
    path = folder / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def median(xs):
    return statistics.median(xs)


def long_run(folder: Path, repeats: int, fmt: str) -> dict:
    scen = scenario_file(folder, "long", 600.0)
    walls, loops, ratios, rss = [], [], [], []
    for i in range(repeats):
        out = folder / f"long_{fmt}"
        wall, mb = timed(["run", str(scen), "--backend", "compiled", "--format", fmt, "--out", str(out)], folder)
        loop = json.loads((out / "long.json").read_text())["run"]["wall_time_s"]
        walls.append(wall)
        loops.append(loop)
        ratios.append(wall / loop)
        rss.append(mb)
    size = (out / f"long.{fmt}").stat().st_size / 1e6
    return {"wall": walls, "loop": loops, "ratio": ratios, "rss": rss, "size_MB": size, "out": out}


def csv_check(folder: Path, arrow_file: Path) -> str:
    """The streamed file against the CSV of the same run written the old way."""
    import numpy as np

    from cosim.studies import experiments
    from cosim.scenarios import scenario as sc
    from cosim.master.results import read_time_histories

    s = sc.load(scenario_file(folder, "long", 600.0)).replace(simulation={"backend": "compiled"})
    result, _ = experiments.run_scenario(s, {})  # in memory, as mr-cosim run did before
    old = folder / "old.csv"
    t0 = time.perf_counter()
    np.savetxt(old, np.column_stack([result.time, result.data]), delimiter=",", header=",".join(result.names),
               comments="", fmt="%.17g")
    t_write = time.perf_counter() - t0
    del result
    with open(old, encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    table = np.loadtxt(old, delimiter=",", skiprows=1)
    new = read_time_histories(arrow_file)
    same_names = list(new.names) == header
    same = (table.shape == (len(new), len(new.names)) and np.array_equal(table[:, 0].view(np.int64),
                                                                          new.time.view(np.int64))
            and np.array_equal(table[:, 1:].view(np.int64), new.data.view(np.int64)))
    size = old.stat().st_size / 1e6
    old.unlink()
    return (f"   old-way CSV ({size:.0f} MB, numpy.savetxt {t_write:.1f} s) parsed back against the streamed Arrow "
            f"file: {table.shape[0]} rows x {table.shape[1]} columns, names {'equal' if same_names else 'DIFFER'}, "
            f"values {'equal bit for bit' if same else 'DIFFER'}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-hour", action="store_true", help="skip the hour of simulated time")
    ap.add_argument("--no-csv-check", action="store_true", help="skip the comparison with the old-way CSV")
    args = ap.parse_args()
    print("load average (1, 5, 15 min) at the start: " + ", ".join(f"{x:.1f}" for x in os.getloadavg())
          + f" on {os.cpu_count()} cores (other work on the machine slows the loop and the rest alike)")
    with tempfile.TemporaryDirectory(prefix="bench_results_") as tmp:
        folder = Path(tmp)
        timed(["run", str(scenario_file(folder, "warm", 1.0)), "--backend", "compiled", "--out", str(folder / "w")],
              folder)  # the compiled library, the page cache
        r = long_run(folder, args.repeats, "arrow")
        print(f"1. mr-cosim run, 600 s band-limited, compiled, every output at 1 ms (600001 rows), {args.repeats} "
              "repeats, medians")
        print(f"   format arrow: command {median(r['wall']):.2f} s, loop (wall_time_s) {median(r['loop']):.2f} s, "
              f"command / loop {median(r['ratio']):.2f} (runs: {', '.join(f'{x:.2f}' for x in r['ratio'])}; "
              f"target <= 3), peak memory {median(r['rss']):.0f} MB (max {max(r['rss']):.0f}; target <= 200), "
              f"file {r['size_MB']:.0f} MB")
        one = scenario_file(folder, "one", 1.0)
        runs = [timed(["run", str(one), "--backend", "compiled", "--out", str(folder / "one")], folder)[0]
                for _ in range(max(5, args.repeats))]
        making = motion_time(folder, scenario_file(folder, "long", 600.0), max(5, args.repeats))
        outside = median(r["wall"]) - median(r["loop"])
        print(f"   outside the loop: {outside:.2f} s = start-up {median(runs):.2f} s (the 1 s run, item 2) + the rest "
              f"{outside - median(runs):.2f} s (the last chunks written and summed, the motion as far as it is not "
              f"hidden behind the imports; making the 600 s motion alone: {making:.3f} s)")
        c = long_run(folder, 1, "csv")
        print(f"   format csv (1 run): command {c['wall'][0]:.2f} s, loop {c['loop'][0]:.2f} s, command / loop "
              f"{c['ratio'][0]:.1f}, peak memory {c['rss'][0]:.0f} MB, file {c['size_MB']:.0f} MB")
        helps = [timed(["--help"], folder)[0] for _ in range(max(5, args.repeats))]
        run_helps = [timed(["run", "--help"], folder)[0] for _ in range(max(5, args.repeats))]
        print(f"2. 1 s compiled run: command {median(runs):.2f} s (target < 1.0); mr-cosim --help {median(helps):.3f} s, "
              f"mr-cosim run --help {median(run_helps):.3f} s (target < 0.3); medians of {len(runs)}")
        if not args.no_hour:
            hour(folder, r)
        print("4. bit for bit")
        if args.no_csv_check:
            print("   (skipped)")
        else:
            print(csv_check(folder, r["out"] / "long.arrow"))
    print("load average at the end: " + ", ".join(f"{x:.1f}" for x in os.getloadavg()))


def motion_time(folder: Path, scen: Path, repeats: int) -> float:
    """Median wall time [s] of making a scenario's ground motion, each in a fresh process (the
    scenario module keeps the motions it made) timed after its imports (what the motion costs
    the command, the imports being paid by the start-up)."""
    code = ("import sys, time\nfrom cosim.scenarios import scenario as sc\ns = sc.load(sys.argv[1])\n"
            "t0 = time.perf_counter()\nsc.ground_motion(s)\nprint(time.perf_counter() - t0)")
    return median(float(subprocess.run([sys.executable, "-c", code, str(scen)], cwd=folder, env=user_env(),
                                       capture_output=True, text=True, check=True).stdout)
                  for _ in range(repeats))


def motion_only(folder: Path, scen: Path) -> tuple:
    """(wall [s], max RSS [MB]) of making a scenario's ground motion alone, in a fresh process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", "import sys\nfrom cosim.scenarios import scenario as sc\n"
                             "sc.ground_motion(sc.load(sys.argv[1]))", str(scen)], cwd=folder, env=user_env())
    _, status, usage = os.wait4(proc.pid, 0)
    return time.perf_counter() - t0, usage.ru_maxrss / 1024.0


def hour(folder: Path, r: dict) -> None:
    print("3. an hour at 1 ms (3600001 rows, every output recorded), compiled, default format")
    elcentro = folder / "hour_elcentro.toml"
    elcentro.write_text('name = "hour_elcentro"\n[simulation]\nduration_s = 3600.0\n', encoding="utf-8")
    for scen, what in ((elcentro, "El Centro (the record, then zero ground motion)"),
                       (scenario_file(folder, "hour", 3600.0), "band-limited, 3600 s")):
        out = folder / scen.stem
        wall, mb = timed(["run", str(scen), "--backend", "compiled", "--out", str(out)], folder)
        doc = json.loads((out / f"{scen.stem}.json").read_text())
        size = (out / f"{scen.stem}.arrow").stat().st_size / 1e6
        m_wall, m_mb = motion_only(folder, scen)
        print(f"   {what}: {doc['rows']} rows written, command {wall:.1f} s, loop {doc['run']['wall_time_s']:.1f} s, "
              f"peak memory {mb:.0f} MB (making the motion alone: {m_mb:.0f} MB, {m_wall:.1f} s), file {size:.0f} MB")
        (out / f"{scen.stem}.arrow").unlink()
    print(f"   (the 600 s run above: peak memory {median(r['rss']):.0f} MB)")


if __name__ == "__main__":
    main()
