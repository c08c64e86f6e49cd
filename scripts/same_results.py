"""Every shipped scenario run on every backend through the installed ``mr-cosim run``, each run
cut to a short duration, and the SHA-256 of its time-history CSV recorded: a refactoring that
changes no behaviour leaves every digest the same.

    python scripts/same_results.py record before.json   # on the old code
    python scripts/same_results.py check before.json    # on the new code: exit 1 on any change

The CSV holds every recorded signal at full precision (17 significant digits), so equal digests
mean bit-identical results. The JSON record beside it is left out: it holds the wall time.

``scripts/same_results.json`` is the record of the code after the house was reordered (the
modules split into packages and folders, one strict-TOML checker, ``cosim.run``, one theta map;
each step was checked against the record of the code before it: every run identical) and after
the 20-floor building's speed work, which moved some results in their last bits on purpose
(the structure's accelerations through a product of fewer rows): 14 shipped scenarios x 3
backends (the OpenSees ones refused on the compiled backend, their refusal recorded). Digests
are of this machine's floating point (BLAS kernels, compiler): record and check on one machine. ``MR_COSIM`` names another command to run (e.g. an older checkout's),
``MR_COSIM_SCENARIOS`` another folder of scenarios.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

SCENARIOS = Path(os.environ.get("MR_COSIM_SCENARIOS",
                                Path(__file__).resolve().parents[1] / "cosim" / "data" / "scenarios"))
DURATION_S = {"fmu": 0.5, "direct": 2.0, "compiled": 2.0}  # every backend; the FMU backend is the slow one


def short(text: str, duration_s: float) -> str:
    """The scenario's TOML with ``[simulation] duration_s`` set to ``duration_s``."""
    lines, out, section = text.splitlines(), [], None
    for line in lines:
        m = re.match(r"\s*\[([^\]]+)\]", line)
        if m:
            section = m.group(1).strip()
        if section == "simulation" and re.match(r"\s*duration_s\s*=", line):
            continue
        out.append(line)
        if m and section == "simulation":
            out.append(f"duration_s = {duration_s!r}")
    if not any(re.match(r"\s*\[simulation\]", line) for line in lines):
        # keys before the first table are top-level: add the table at the end
        out += ["", "[simulation]", f"duration_s = {duration_s!r}"]
    return "\n".join(out) + "\n"


def digests(exe: str) -> dict:
    found = {}
    with tempfile.TemporaryDirectory() as tmp:
        # the short copies sit in a folder beside links to the scenarios' siblings
        # (``../buildings/asce20.npz`` and the like resolve as they do for the shipped files)
        for sibling in SCENARIOS.parent.iterdir():
            if sibling != SCENARIOS:
                (Path(tmp) / sibling.name).symlink_to(sibling)
        (Path(tmp) / "scenarios").mkdir()
        for path in sorted(SCENARIOS.glob("*.toml")):
            for backend in DURATION_S:
                scenario = Path(tmp) / "scenarios" / path.name
                scenario.write_text(short(path.read_text(), DURATION_S[backend]))
                out = Path(tmp) / f"{path.stem}-{backend}"
                run = subprocess.run([exe, "run", str(scenario), "--backend", backend, "--out", str(out),
                                      "--format", "csv"], capture_output=True, text=True, cwd=tmp)
                key = f"{path.stem}/{backend}"
                if run.returncode:
                    # a refusal names the scenario's file: its temporary folder is not part of the answer
                    found[key] = "error: " + (run.stderr.strip().splitlines() or ["?"])[-1].replace(tmp, "<tmp>")
                else:
                    (csv,) = out.glob("*.csv")
                    found[key] = hashlib.sha256(csv.read_bytes()).hexdigest()
                print(key, found[key], flush=True)
    return found


def main(argv) -> int:
    mode, record = argv[1], Path(argv[2])
    exe = os.environ.get("MR_COSIM", str(Path(sys.executable).with_name("mr-cosim")))  # the command to run
    found = digests(exe)
    if mode == "record":
        record.write_text(json.dumps(found, indent=1, sort_keys=True) + "\n")
        return 0
    before = json.loads(record.read_text())
    changed = sorted(k for k in before.keys() | found.keys() if before.get(k) != found.get(k))
    for k in changed:
        print(f"CHANGED {k}: {before.get(k)} -> {found.get(k)}")
    print(f"{len(found) - len(changed)} of {len(before)} runs identical")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
