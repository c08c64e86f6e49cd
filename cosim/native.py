"""Build MRControllerNative.fmu: the MRController compiled from C99, no Python needed to run it.

The C sources live in ``fmus/controller_native/`` (``src/``: the control law ``mrc_law.c``, the
clipped-optimal design ``mrc_lqg.c``, the FMI 2.0 interface ``fmi2_mrcontroller.c``;
``include/``: the FMI 2.0 headers). What makes the two builds the same FMU is generated here
from the Python build's variable table (``fmus.controller.mr_controller_fmu.variable_table``):

* ``mrc_model.h``: value references, names, units, start values and declared ranges of every
  variable, and the function that fills the C configuration from the parameter values;
* ``modelDescription.xml``: the same variables, names, value references, units, descriptions,
  start values and ranges as ``MRController.fmu``, plus what pythonfmu cannot write
  (``needsExecutionTool="false"``, ``SourceFiles``, ``LogCategories``, ``InitialUnknowns``).

The FMU carries ``sources/`` (so an importer on another platform can compile it, e.g. with
``fmpy compile``) and ``binaries/linux64`` built with the machine's C compiler; with
``win64=True`` also ``binaries/win64`` from the mingw-w64 cross compiler
(``x86_64-w64-mingw32-gcc``, Debian package ``gcc-mingw-w64-x86-64``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Optional, Sequence

import fmus
from fmus import fmu_support as fmi
from fmus.constants import DEFAULT_STEP_S
from fmus.controller import mr_controller_fmu as ctl
from fmus.controller import mr_controller_laws as law

MODEL_IDENTIFIER = "MRControllerNative"
NATIVE_DIR = Path(fmus.__file__).resolve().parent / "controller_native"
SOURCE_FILES = ("fmi2_mrcontroller.c", "mrc_law.c", "mrc_lqg.c")
HEADER_FILES = ("mrc_law.h", "mrc_lqg.h", "mrc_damper.h")
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: Flags of the shipped binaries. -ffp-contract=off: no fused multiply-add, so that every
#: operation rounds as in the Python build (IEEE double, one rounding per operation).
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-pedantic")
MINGW_CC = "x86_64-w64-mingw32-gcc"

#: ControllerConfig field -> C expression of mrc_config (see mrc_law.h)
_C_SCALARS = {
    "passive_voltage_V": "passive_voltage_V", "v_max_V": "v_max_V", "zeta": "zeta",
    "omega_rad_per_s": "omega_rad_per_s", "kappa_N_s_per_m": "kappa_N_s_per_m",
    "lambda1": "lambda1", "lambda2": "lambda2", "mu": "mu", "observer_gain_L": "observer_gain_L",
    "sigma_1_N_s_per_m": "sigma_1_N_s_per_m", "delta": "delta",
    "lqg_accel_weight_s4_per_m2": "lqg_accel_weight", "lqg_force_weight_per_N2": "lqg_force_weight",
    "lqg_ground_accel_intensity_m2_per_s3": "lqg_ground_accel_intensity",
    "lqg_accel_noise_intensity_m2_per_s3": "lqg_accel_noise_intensity",
    "lqg_disp_noise_intensity_m2_s": "lqg_disp_noise_intensity",
    "max_abs_displacement_m": "max_abs_displacement_m",
    "max_abs_velocity_m_per_s": "max_abs_velocity_m_per_s",
    "max_abs_accel_m_per_s2": "max_abs_accel_m_per_s2", "max_abs_force_N": "max_abs_force_N",
    "dead_zone_N": "dead_zone_N", "leakage_per_s": "leakage_per_s", "gain_margin": "gain_margin",
    "lyapunov_displacement_weight": "lyapunov_displacement_weight",
    "ground_velocity_cutoff_rad_per_s": "ground_velocity_cutoff_rad_per_s",
    "friction_gain_N_per_m": "friction_gain_N_per_m",
}
_C_MATRICES = {"nominal_mass_matrix": "nominal_mass", "nominal_stiffness_matrix": "nominal_stiffness",
               "nominal_damping_matrix": "nominal_damping"}
_C_VECTORS = {
    "Gamma_diag": "Gamma_diag", "P_diag": "P_diag", "damper_initial_estimates": "damper_initial",
    "damper_lower_bounds": "damper_lower", "damper_upper_bounds": "damper_upper",
    "structure_initial_estimates": "structure_initial", "structure_lower_bounds": "structure_lower",
    "structure_upper_bounds": "structure_upper",
}


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(x: float) -> str:
    r = repr(float(x))
    return r if ("e" in r or "." in r or "inf" in r or "nan" in r) else r + ".0"


def _macro(name: str) -> str:
    return "MRC_VR_" + "".join(ch if ch.isalnum() else "_" for ch in name.upper()).strip("_")


def _table(n_stories: int) -> list:
    return ctl.variable_table(n_stories)


def source_digest(n_stories: int) -> str:
    """Hash of everything the binary is built from (sources, headers, variable table).

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    str
        Hex digest.
    """
    digest = hashlib.sha256()
    for folder in ("src", "include"):
        for path in sorted((NATIVE_DIR / folder).glob("*.[ch]")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    digest.update(repr([(s.name, s.causality, s.unit, s.start, s.type, s.min, s.max, s.min_exclusive,
                         s.max_exclusive, s.rule, s.description) for s in _table(n_stories)]).encode())
    digest.update(str(n_stories).encode())
    return digest.hexdigest()


def guid(n_stories: int) -> str:
    """A GUID that changes whenever the sources or the interface change (FMI 2.0 sec 2.2.1).

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    str
    """
    return "{" + str(uuid.UUID(source_digest(n_stories)[:32])) + "}"


def model_header(n_stories: int) -> str:
    """``mrc_model.h``: the variable table as C data, for ``fmi2_mrcontroller.c``.

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    str
        The C text.
    """
    table = _table(n_stories)
    index = {s.name: i for i, s in enumerate(table)}
    n_inputs = sum(1 for s in table if s.causality == "input")
    assert [s.causality for s in table[:n_inputs]] == ["input"] * n_inputs
    assert [s.name for s in table[:n_inputs]] == ctl.input_names(n_stories)
    lay = ctl.input_layout(n_stories)
    lines = [
        "/* Generated by cosim/native.py from fmus/controller/mr_controller_fmu.py:variable_table.",
        " * Do not edit: rebuild the FMU (mr-cosim build --native). */",
        "#ifndef MRC_MODEL_H", "#define MRC_MODEL_H", "",
        '#include "mrc_law.h"', "",
        f"#define MRC_MODEL_IDENTIFIER {_c_string(MODEL_IDENTIFIER)}",
        f"#define MRC_GUID {_c_string(guid(n_stories))}",
        f"#define MRC_N_STORIES {n_stories}",
        f"#define MRC_NVARS {len(table)}",
        f"#define MRC_N_INPUTS {n_inputs}",
        "#define MRC_REAL 0", "#define MRC_INTEGER 1",
        "#define MRC_INPUT 0", "#define MRC_PARAMETER 1", "#define MRC_OUTPUT 2", "",
        "typedef struct {",
        "    const char *name; const char *unit; int type; int causality; double start;",
        "    int has_min, has_max, min_exclusive, max_exclusive; double min, max;",
        "    const char *rule_text;",
        "} mrc_var;", "",
    ]
    for i, s in enumerate(table):
        lines.append(f"#define {_macro(s.name)} {i}")
    lines += [
        f"#define MRC_VR_DAMPER_ESTIMATE_FIRST {index['damper_estimate.sigma_a']}",
        f"#define MRC_VR_STRUCTURE_ESTIMATE_FIRST {index['structure_estimate[1]']}",
        f"#define MRC_VR_DAMPER_INITIAL_FIRST {index['damper_initial.sigma_a']}",
        f"#define MRC_VR_STRUCTURE_INITIAL_FIRST {index['structure_initial[1]']}",
        f"#define MRC_N_THETA {2 * n_stories + 1}",
        f"#define MRC_IN_GROUND_ACCELERATION {lay['ground_acceleration']}",
        f"#define MRC_IN_DAMPER_FORCE {lay['damper_force']}", "",
        "/* the positions of the law's per-floor inputs among the inputs (floor 1 first) */",
        *(f"static const int MRC_IN_{key.upper()}[{n_stories}] = {{{', '.join(str(i) for i in lay[key])}}};"
          for key in ("displacement", "velocity", "absolute_acceleration", "other_damper_force")), "",
        "static const mrc_var MRC_VARS[MRC_NVARS] = {",
    ]
    causality = {"input": "MRC_INPUT", "parameter": "MRC_PARAMETER", "output": "MRC_OUTPUT"}
    for s in table:
        unit = "" if s.unit == "1" else s.unit
        rule = s.rule_text if s.causality == "parameter" else ""
        lines.append(
            f"    {{{_c_string(s.name)}, {_c_string(unit)}, "
            f"{'MRC_REAL' if s.type == 'Real' else 'MRC_INTEGER'}, {causality[s.causality]}, "
            f"{_c_double(s.start)}, {int(s.min is not None)}, {int(s.max is not None)}, "
            f"{int(s.min_exclusive)}, {int(s.max_exclusive)}, "
            f"{_c_double(s.min if s.min is not None else 0.0)}, "
            f"{_c_double(s.max if s.max is not None else 0.0)}, {_c_string(rule)}}},")
    lines += ["};", ""]
    # the configuration from the parameter values
    body = []
    body.append(f"    c->strategy = iv[{index['strategy']}];")
    body.append(f"    c->a0_sensitivity = iv[{index['identification.a0_sensitivity']}];")
    body.append(f"    c->lqg_regulated_floor = iv[{index['lqg.regulated_floor']}];")
    for name, field, _, _ in ctl.SCALARS:
        body.append(f"    c->{_C_SCALARS[field]} = r[{index[name]}];")
    for names, field, _, _ in ctl.vector_parameters(n_stories):
        if len(names) == 5:  # the damper's five: copied
            for k, name in enumerate(names):
                body.append(f"    c->{_C_VECTORS[field]}[{k}] = r[{index[name]}];")
        else:  # theta_S's 2N + 1, consecutive in the table: pointed to
            assert [index[name] for name in names] == list(range(index[names[0]], index[names[0]] + len(names)))
            body.append(f"    c->{_C_VECTORS[field]} = r + {index[names[0]]};")
    for stem, field, _, _ in ctl.MATRICES:  # row-major, consecutive
        first = index[f"{stem}[1,1]"]
        assert index[f"{stem}[{n_stories},{n_stories}]"] == first + n_stories * n_stories - 1
        body.append(f"    c->{_C_MATRICES[field]} = r + {first};")
    body.append(f"    c->damper_story = iv[{index['damper_story']}];")
    body.append(f"    c->system_damper = iv + {index['system.damper[1]']};")
    body.append(f"    c->n_stories = {n_stories};")
    lines += ["/* the configuration from the variables r (Real) and iv (Integer); the law's vectors and",
              " * matrices point into r and iv, which must outlive the law */",
              "static void mrc_fill_config(const double *r, const int *iv, mrc_config *c) {", *body, "}", "",
              "#endif", ""]
    return "\n".join(lines)


def _initial_dependencies(name: str, index: dict) -> list:
    """Parameters an output's value in initialization mode depends on (InitialUnknowns)."""
    if name.startswith("damper_estimate."):
        entry = name.split(".", 1)[1]
        deps = [f"damper_initial.{entry}"]
        if entry in ("a0", "sigma_2"):
            deps.append("identification.sigma_1")
        return [index[d] + 1 for d in deps]
    if name.startswith("structure_estimate["):
        return [index["structure_initial[" + name.split("[", 1)[1]] + 1]
    return []


def model_description(n_stories: int) -> str:
    """``modelDescription.xml`` of MRControllerNative.fmu, from the Python build's table.

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    str
        The XML text.
    """
    from xml.sax.saxutils import quoteattr as q  # here: it imports urllib.request, which a run does not need

    table = _table(n_stories)
    index = {s.name: i for i, s in enumerate(table)}
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_IDENTIFIER}" guid={q(guid(n_stories))}'
           f' description={q(ctl.MRController.description + " (native C build: no Python needed)")}'
           f' author={q(fmi.AUTHOR)} version={q(fmi.VERSION)} license={q(fmi.LICENSE)}'
           f' generationTool="mr-cosim {fmi.VERSION} (cosim/native.py)"'
           ' variableNamingConvention="structured" numberOfEventIndicators="0">',
           f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false"'
           ' canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"'
           ' maxOutputDerivativeOrder="0" canRunAsynchronuously="false"'
           ' canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"'
           ' canGetAndSetFMUstate="true" canSerializeFMUstate="true"'
           ' providesDirectionalDerivative="false">',
           '    <SourceFiles>']
    out += [f'      <File name="{f}"/>' for f in SOURCE_FILES]
    out += ['    </SourceFiles>', '  </CoSimulation>', '  <UnitDefinitions>']
    for unit in sorted({s.unit for s in table if s.type == "Real"}):
        base = " ".join(f'{k}="{v}"' for k, v in fmi.UNIT_BASE_EXPONENTS[unit].items())
        out.append(f'    <Unit name={q(unit)}><BaseUnit{(" " + base) if base else ""}/></Unit>')
    out += ['  </UnitDefinitions>', '  <LogCategories>',
            '    <Category name="logEvents" description="Instantiation and other events (only with loggingOn)"/>',
            '    <Category name="logStatusWarning" description="Warnings"/>',
            '    <Category name="logStatusDiscard" description="Rejected steps: non-finite input, bad step size"/>',
            '    <Category name="logStatusError" description="Illegal calls, invalid parameters"/>',
            '    <Category name="logStatusFatal" description="Unrecoverable errors"/>',
            '  </LogCategories>',
            f'  <DefaultExperiment startTime="0.0" stepSize="{DEFAULT_STEP_S!r}"/>',
            '  <ModelVariables>']
    for i, s in enumerate(table):
        variability = s.variability.name
        attrs = (f'name={q(s.name)} valueReference="{i}" description={q(s.description)}'
                 f' causality="{s.causality}" variability="{variability}"')
        type_attrs = []
        if s.causality == "output":
            attrs += ' initial="calculated"'
        elif s.causality == "parameter":
            attrs += ' initial="exact"'
        if s.type == "Real":
            type_attrs.append(f'unit={q(s.unit)}')
        if s.causality != "output":
            type_attrs.append(f'start="{int(s.start) if s.type == "Integer" else repr(float(s.start))}"')
        for attribute, bound in (("min", s.min), ("max", s.max)):
            if bound is not None:
                type_attrs.append(f'{attribute}="{int(bound) if s.type == "Integer" else repr(float(bound))}"')
        out.append(f'    <ScalarVariable {attrs}><{s.type} {" ".join(type_attrs)}/></ScalarVariable>')
    out += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    outputs = [i for i, s in enumerate(table) if s.causality == "output"]
    for i in outputs:
        deps = " ".join(str(index[d] + 1) for d in table[i].depends_on)
        out.append(f'      <Unknown index="{i + 1}" dependencies="{deps}"/>')
    out += ['    </Outputs>', '    <InitialUnknowns>']
    for i in outputs:
        deps = _initial_dependencies(table[i].name, index)
        kinds = " ".join("dependent" for _ in deps)
        extra = f' dependenciesKind="{kinds}"' if deps else ""
        out.append(f'      <Unknown index="{i + 1}" dependencies="{" ".join(map(str, deps))}"{extra}/>')
    out += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(out)


def c_compiler() -> Optional[str]:
    """The machine's C compiler (``$CC``, else cc or gcc), or None.

    Returns
    -------
    str or None
    """
    for candidate in (os.environ.get("CC"), "cc", "gcc"):
        if candidate and shutil.which(candidate):
            return shutil.which(candidate)
    return None


def law_constants() -> str:
    """The constants of ``mrc_law.h`` that the Python law defines: the strategy codes and the
    identification test's design step, amplitude and frequency.

    Returns
    -------
    str
        C ``#define`` lines (doubles written as Python's shortest round-trip repr, which a C
        compiler reads back to the same double).
    """
    lines = [f"/* from fmus/controller/mr_controller_laws.py: STRATEGIES and the constants of"
             f" balanced_coordinate_scale */"]
    for name, code in law.STRATEGIES.items():
        lines.append(f"#define MRC_STRATEGY_{name.upper().replace('-', '_')} {code}")
    lines.append(f"#define MRC_STRATEGY_DEFAULT {law.ControllerConfig.strategy}")
    for macro, value in (("MRC_DESIGN_STEP_S", law.DESIGN_STEP_S),
                         ("MRC_BALANCE_AMPLITUDE_M", law.BALANCE_AMPLITUDE_M),
                         ("MRC_BALANCE_FREQUENCY_HZ", law.BALANCE_FREQUENCY_HZ)):
        lines.append(f"#define {macro} {float(value)!r}")
    return "\n".join(lines) + "\n"


def update_law_header(check: bool = False) -> bool:
    """Write :func:`law_constants` into the generated block of ``src/mrc_law.h``.

    Parameters
    ----------
    check : bool
        Only compare; write nothing.

    Returns
    -------
    bool
        True if the header was (or, with ``check``, would be) changed.
    """
    from .builds.generated import replace_block

    path = NATIVE_DIR / "src" / "mrc_law.h"
    old = path.read_text(encoding="utf-8")
    new = replace_block(old, "law constants", law_constants(), style="c")
    if new != old and not check:
        path.write_text(new, encoding="utf-8")
    return new != old


def write_sources(dest: Path, n_stories: int) -> list[Path]:
    """Copy the C sources and headers and write the generated ``mrc_model.h`` into ``dest``.

    Parameters
    ----------
    dest : Path
        Destination folder (created).
    n_stories : int
        Stories.

    Returns
    -------
    list of Path
        The files written.
    """
    dest.mkdir(parents=True, exist_ok=True)
    written = []
    for name in SOURCE_FILES + HEADER_FILES:
        written.append(Path(shutil.copy2(NATIVE_DIR / "src" / name, dest / name)))
    for name in FMI_HEADERS:
        written.append(Path(shutil.copy2(NATIVE_DIR / "include" / name, dest / name)))
    (dest / "mrc_model.h").write_text(model_header(n_stories), encoding="utf-8")
    written.append(dest / "mrc_model.h")
    return written


def compile_shared_library(sources_dir: Path, out: Path, compiler: Optional[str] = None,
                           extra_flags: Sequence[str] = (), warnings_as_errors: bool = False,
                           sources: Sequence[str] = SOURCE_FILES, hidden: bool = True,
                           what: Optional[str] = None) -> Path:
    """Compile C sources of ``sources_dir`` into one shared library ``out`` with :data:`CFLAGS`;
    raise RuntimeError with the compiler's messages if it fails (or, with
    ``warnings_as_errors``, if it warns: the sources are warning-free with gcc 12 at -Wall
    -Wextra -pedantic, tested; another compiler's warnings are passed on as a Python warning).

    The one compiler call of the project: the FMU's library (the defaults) and the compiled
    backend's closed loop (``cosim/master/backends/compiled.py``: its own sources, every
    function visible).

    Parameters
    ----------
    sources_dir : Path
        The folder :func:`write_sources` filled.
    out : Path
        The library to write.
    compiler : str, optional
        Default: :func:`c_compiler`.
    extra_flags : sequence of str
        Flags after :data:`CFLAGS`.
    warnings_as_errors : bool
        Add ``-Werror``.
    sources : sequence of str
        The files of ``sources_dir`` to compile (default: the FMU's, :data:`SOURCE_FILES`).
    hidden : bool
        Compile with ``-fvisibility=hidden`` (the FMU exports only its FMI functions); False:
        every function visible.
    what : str, optional
        What is compiled, in messages (default: the library's file name).

    Returns
    -------
    Path
        ``out``.
    """
    cc = compiler or c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC or install gcc): MRControllerNative.fmu "
                           "is compiled from C")
    what = what or out.name
    out.parent.mkdir(parents=True, exist_ok=True)
    windows = "mingw" in Path(cc).name or os.name == "nt"
    cmd = [cc, *CFLAGS, *(() if windows else ("-fPIC",)), *(("-fvisibility=hidden",) if hidden and not windows else ()),
           "-shared", "-I", str(sources_dir), *extra_flags, *[str(sources_dir / f) for f in sources], "-o", str(out)]
    if not windows:
        cmd.append("-lm")
    elif "mingw" in Path(cc).name:
        cmd += ["-static-libgcc"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {what} failed ({' '.join(cmd)}):\n{proc.stderr}")
    if proc.stderr.strip():
        if warnings_as_errors:
            raise RuntimeError(f"compiling {what} gave warnings:\n{proc.stderr}")
        import warnings

        warnings.warn(f"compiling {what}: {proc.stderr.strip()}", stacklevel=3)
    return out


def build_native_fmu(out_dir: Path | str = Path("build") / "fmus", n_stories: int = 3,
                     win64: Optional[bool] = None) -> Path:
    """Build ``MRControllerNative.fmu`` into ``out_dir`` and return its path.

    ``win64``: True requires the mingw-w64 cross compiler, None adds the win64 binary when the
    compiler is installed, False never.

    Parameters
    ----------
    out_dir : str or Path
        Destination folder.
    n_stories : int
        Stories (fixed in the FMU).
    win64 : bool, optional
        True: require the win64 binary; False: none; None: where the cross compiler is found.

    Returns
    -------
    Path
        The FMU written.
    """
    from .builds.build import check_stories

    check_stories(n_stories)
    mingw = shutil.which(MINGW_CC)
    if win64 and mingw is None:
        raise RuntimeError(f"win64 = True needs {MINGW_CC} (Debian package gcc-mingw-w64-x86-64)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="mrcosim_native_") as tmp:
        stage = Path(tmp)
        (stage / "modelDescription.xml").write_text(model_description(n_stories), encoding="utf-8")
        src = stage / "sources"
        write_sources(src, n_stories)
        compile_shared_library(src, stage / "binaries" / "linux64" / f"{MODEL_IDENTIFIER}.so")
        if mingw and win64 is not False:
            compile_shared_library(src, stage / "binaries" / "win64" / f"{MODEL_IDENTIFIER}.dll", mingw)
        doc = stage / "documentation"
        doc.mkdir()
        shutil.copy2(NATIVE_DIR / "README.md", doc / "README.md")
        fmu = out_dir / f"{MODEL_IDENTIFIER}.fmu"
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(stage.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(stage).as_posix())
    return fmu
