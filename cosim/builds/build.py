"""Build the project's FMUs with pythonfmu and validate them with fmpy.

Each FMU bundles the whole ``fmus`` package (physics + FMI wiring) under a top-level name unique
to that FMU and to the package's content, ``<model>_<hash>``: FMUs loaded in one host process
share one Python module cache (DESIGN.md section 5), so two FMUs must never import a helper by
the same name unless it is the very same code. The FMU script itself is the in-tree
``fmus/<folder>/<script>`` with its ``fmus.`` imports rewritten to that bundled name.

Options fixed at build time (the number of stories) travel in ``resources/build_options.json``.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional

import fmus

FMUS_DIR = Path(fmus.__file__).resolve().parent
DEFAULT_OUT_DIR = Path("build") / "fmus"
MAX_STORIES = 50


@dataclass(frozen=True)
class FmuSource:
    """Where an FMU's script lives in the package and what it is called.

    Attributes
    ----------
    model_name : str
        The FMU's model name.
    folder : str
        Its folder under ``fmus/``.
    script : str
        The FMU script in that folder.
    takes_stories : bool
        Whether the number of stories is fixed at build time.
    """

    model_name: str
    folder: str
    script: str
    takes_stories: bool


FMU_SOURCES: dict[str, FmuSource] = {
    "MRDamper": FmuSource("MRDamper", "damper", "mr_damper_fmu.py", False),
    "ShearFrame": FmuSource("ShearFrame", "structure", "shear_frame_fmu.py", True),
    "MRController": FmuSource("MRController", "controller", "mr_controller_fmu.py", True),
    "GroundTable": FmuSource("GroundTable", "ground", "ground_table_fmu.py", False),
}

#: FMUs built on request only (not by :func:`build_all`): the OpenSees structure carries a user's
#: model script (:func:`build_opensees_fmu`).
ON_REQUEST_SOURCES: dict[str, FmuSource] = {
    "OpenSeesStructure": FmuSource("OpenSeesStructure", "structure", "opensees_structure_fmu.py", True),
}

#: model options that differ from :data:`MODEL_OPTIONS`: openseespy keeps one model per process
#: and its state cannot be saved and restored.
MODEL_OPTION_OVERRIDES: dict[str, dict] = {
    "OpenSeesStructure": dict(canGetAndSetFMUstate=False, canSerializeFMUstate=False,
                              canBeInstantiatedOnlyOncePerProcess=True),
}

# pythonfmu model options: our FMUs save/restore state and accept any step size.
MODEL_OPTIONS = dict(
    needsExecutionTool=True,
    canHandleVariableCommunicationStepSize=True,
    canGetAndSetFMUstate=True,
    canSerializeFMUstate=True,
    canBeInstantiatedOnlyOncePerProcess=False,
)

_FMUS_IMPORT = re.compile(r"^(\s*)(from|import)\s+fmus(\.|\s)", re.MULTILINE)


def available_models() -> list[str]:
    """Models whose script exists in this version of the package.

    Returns
    -------
    list of str
    """
    return [name for name, src in FMU_SOURCES.items() if (FMUS_DIR / src.folder / src.script).is_file()]


def package_hash() -> str:
    """Short hash of every bundled source file: a new version of the code gets a new name.

    Returns
    -------
    str
        Ten hex digits.
    """
    digest = hashlib.sha256()
    for path in sorted(FMUS_DIR.rglob("*.py")):
        digest.update(path.relative_to(FMUS_DIR).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:10]


def check_stories(n_stories) -> int:
    """``n_stories`` if it is an integer in 2..MAX_STORIES, else ValueError naming the rule.

    Parameters
    ----------
    n_stories : int
        The number of stories asked for.

    Returns
    -------
    int
        ``n_stories``.

    Raises
    ------
    ValueError
        Naming ``stories``, the value and the rule.
    """
    if isinstance(n_stories, bool) or not isinstance(n_stories, int):
        raise ValueError(f"stories = {n_stories!r}: must be an integer")
    if not 2 <= n_stories <= MAX_STORIES:
        raise ValueError(
            f"stories = {n_stories}: must be between 2 and {MAX_STORIES} "
            "(the adaptive controller measures floors 1 and 2)")
    return n_stories


def build_fmu(model_name: str, out_dir: Path | str = DEFAULT_OUT_DIR, n_stories: int = 3,
              extra_resources: Optional[dict] = None, build_options: Optional[dict] = None) -> Path:
    """Build one FMU into ``out_dir`` and return its path.

    Parameters
    ----------
    model_name
        one of :data:`FMU_SOURCES` (``MRDamper``, ``ShearFrame``, ``MRController``,
        ``GroundTable``).
    out_dir
        destination folder (created if missing).
    n_stories
        number of stories, fixed in the FMU (structure and controller only).
    extra_resources
        ``{file name: text}`` written into the FMU's resources. GroundTable
        gets the benchmark record (El Centro 1940 NS compressed five times) unless one is given
        here as ``ground_motion.csv``.
    build_options
        further entries of ``resources/build_options.json`` (OpenSeesStructure: its script).

    Returns
    -------
    Path
        The FMU written.
    """
    from pythonfmu import FmuBuilder  # imported here: only building needs it

    src = FMU_SOURCES.get(model_name) or ON_REQUEST_SOURCES.get(model_name)
    if src is None:
        raise ValueError(f"model = {model_name!r}: must be one of {sorted(FMU_SOURCES) + sorted(ON_REQUEST_SOURCES)}")
    script = FMUS_DIR / src.folder / src.script
    if not script.is_file():
        raise ValueError(f"model = {model_name!r}: its script {src.folder}/{src.script} is not in this version")
    check_stories(n_stories)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lib_name = f"{model_name.lower()}_{package_hash()}"
    with tempfile.TemporaryDirectory(prefix=f"mrcosim_{model_name}_") as tmp:
        stage = Path(tmp)
        lib = stage / lib_name
        shutil.copytree(FMUS_DIR, lib, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*_fmu.py", "*.md",
                                                                  "controller_native"))
        staged_script = stage / src.script
        staged_script.write_text(_FMUS_IMPORT.sub(rf"\1\2 {lib_name}\3", script.read_text(encoding="utf-8")),
                                 encoding="utf-8")
        options = stage / "build_options.json"
        options.write_text(json.dumps({**(build_options or {}), "n_stories": n_stories, "bundle": lib_name}),
                           encoding="utf-8")
        extras = dict(extra_resources or {})
        if model_name == "GroundTable" and "ground_motion.csv" not in extras:
            from ..scenarios.ground_motions import elcentro, record_csv_text

            extras["ground_motion.csv"] = record_csv_text(elcentro().scaled(time_scale=0.2))
        extra_paths = []
        for name, text in extras.items():
            if "/" in name or "\\" in name or name in ("build_options.json", src.script):
                raise ValueError(f"extra_resources: {name!r} must be a plain file name, not a reserved one")
            (stage / name).write_text(text, encoding="utf-8")
            extra_paths.append(stage / name)
        doc_dir = stage / "documentation"
        doc_dir.mkdir()
        readme = FMUS_DIR / src.folder / "README.md"
        if readme.is_file():
            shutil.copy2(readme, doc_dir / "README.md")
        fmu = FmuBuilder.build_FMU(
            staged_script,
            dest=out_dir / f"{model_name}.fmu",
            project_files=[lib, options, *extra_paths],
            documentation_folder=doc_dir,
            **{**MODEL_OPTIONS, **MODEL_OPTION_OVERRIDES.get(model_name, {})},
        )
    return Path(fmu)


def build_opensees_fmu(script: Path | str, out_dir: Path | str = DEFAULT_OUT_DIR, n_stories: int = 3,
                       parameters: Optional[dict] = None) -> Path:
    """Build ``OpenSeesStructure.fmu`` carrying the openseespy model ``script`` in its resources.

    Parameters
    ----------
    script : str or Path
        The model script (the convention of ``fmus/structure/opensees_frame.py``, docs/opensees.md).
    out_dir : str or Path
        Destination folder (created if missing).
    n_stories : int
        The script's floors (``len(FLOOR_NODES)``), fixed in the FMU; checked when it is initialised.
    parameters : dict, optional
        The script's ``PARAMETERS`` (name -> a number or a sequence of numbers), fixed in the FMU
        (``opensees_parameters`` in ``resources/build_options.json``).

    Returns
    -------
    Path
        The FMU written.
    """
    script = Path(script)
    if not script.is_file():
        raise ValueError(f"opensees_script = {str(script)!r}: no such file")
    if script.suffix != ".py" or script.name in ("build_options.json", "opensees_structure_fmu.py"):
        raise ValueError(f"opensees_script = {str(script)!r}: must be a Python (openseespy) script, *.py")
    return build_fmu("OpenSeesStructure", out_dir, n_stories,
                     extra_resources={script.name: script.read_text(encoding="utf-8")},
                     build_options={"opensees_script": script.name,
                                    "opensees_parameters": {str(k): list(v) if isinstance(v, (list, tuple)) else v
                                                            for k, v in (parameters or {}).items()}})


def build_all(out_dir: Path | str = DEFAULT_OUT_DIR, n_stories: int = 3,
              models: Optional[Iterable[str]] = None) -> list[Path]:
    """Build every available FMU (or the named ones) into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Destination folder.
    n_stories : int
        Stories of the structure and controller FMUs.
    models : iterable of str, optional
        Model names; default every available one.

    Returns
    -------
    list of Path
        The FMUs written.
    """
    names = list(models) if models is not None else available_models()
    return [build_fmu(name, out_dir, n_stories) for name in names]


def validate(paths: Iterable[Path | str]) -> dict[str, list[str]]:
    """Run fmpy's validation on each FMU; return the problems per file (empty lists if clean).

    Parameters
    ----------
    paths : iterable of str or Path
        The FMUs.

    Returns
    -------
    dict of str to list of str
        Path -> fmpy's problems.
    """
    from fmpy.validation import validate_fmu

    return {str(p): list(validate_fmu(str(p))) for p in paths}
