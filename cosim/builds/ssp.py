"""Export a coupled system as an SSP 1.0 package that another master (e.g. libcosim) can run.

The system is described once, by the master's connection table (:mod:`cosim.master`,
DESIGN.md section 4); :func:`write_ssp` turns that table, the FMUs, their parameters, the step
and the ground motion into a System Structure and Parameterization package (SSP 1.0, Modelica
Association 2019), a zip::

    SystemStructure.ssd            the system: components, connectors, connections, units,
                                   default experiment (start, stop, fixed step)
    resources/GroundTable.fmu      the ground motion, as an FMU (the record in its resources/)
    resources/ShearFrame.fmu       the FMUs of the connection table
    resources/MRDamper.fmu
    resources/MRController.fmu
    resources/<instance>.ssv       one parameter set per component that has parameters

The master's own excitation ``ground.acceleration`` becomes a component ``ground`` (the
GroundTable FMU, :mod:`fmus.ground.ground_table_fmu`) whose output ``acceleration`` is the
record linearly interpolated at the communication points, as the master samples it.

libcosim (Open Simulation Platform) reads (``src/cosim/builds/ssp/ssp_parser.cpp``): the SSD's
``ssd:DefaultExperiment`` (``startTime``, ``stopTime``) and, in its ``ssd:Annotations``, an
``ssc:Annotation type="com.opensimulationplatform"`` holding
``osp:Algorithm/osp:FixedStepAlgorithm baseStepSize="..."`` [s] (without it libcosim needs the
step as an argument); components with ``source`` relative to the SSD; ``ssd:Connectors`` with
``kind`` and a type child (``ssc:Real``, ``ssc:Integer``, ...); ``ssd:ParameterBindings`` with a
``source`` (an ``.ssv`` file, relative to the SSD) whose ``ssv:Parameter`` values it sets as
initial values; ``ssd:Connections``. Its XML reader matches the literal prefixes ``ssd:``,
``ssc:``, ``ssv:`` and ``osp:``: the files use exactly those.

:func:`run_libcosim` runs such a package in libcosim through ``libcosimpy`` (an optional
dependency). libcosim's fixed-step algorithm is a Jacobi scheme; :mod:`cosim.master` in order
``"jacobi"`` mimics it (see ``tests/master/test_ssp.py`` for the comparison). One difference remains:
libcosim's clock counts integer nanoseconds and ``fmi2DoStep`` receives ``t_k = k h_ns / 1e9``
and ``h_k = t_k+1 - t_k``, which differ from the master's ``k h`` and ``h`` in the last bits
(relative 1e-16 .. 5e-13). The passive and clipped-optimal loops agree with the master to
~1e-14; the adaptive loop amplifies such last-bit differences to ~1e-8 within 2 s.
"""

from __future__ import annotations

import math
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Sequence, Union
from xml.etree import ElementTree as ET

from fmus.ground import ground_table as gt

from ..scenarios.ground_motions import record_csv_text
from ..master import GROUND, INTERCHANGEABLE_MODELS, Connection

__all__ = [
    "NAMESPACES",
    "SSD_FILE",
    "OSP_ANNOTATION_TYPE",
    "DEFAULT_MODELS",
    "GROUND_TABLE_MODEL",
    "FmuVariable",
    "FmuInterface",
    "read_fmu_interface",
    "record_csv_text",
    "with_record",
    "build_ground_table_fmu",
    "write_ssp",
    "scenario_ssp_inputs",
    "export_scenario_ssp",
    "run_libcosim",
    "run_libcosim_isolated",
]

#: SSP 1.0 namespaces (SSP 1.0 standard, section 1.4), plus the OSP annotation namespace.
NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
SSD_FILE = "SystemStructure.ssd"
#: Annotation type libcosim reads for its fixed-step algorithm.
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
GROUND_TABLE_MODEL = "GroundTable"
#: Instance -> model of the benchmark system (the master's instance names).
DEFAULT_MODELS = {GROUND: GROUND_TABLE_MODEL, "structure": "ShearFrame", "damper": "MRDamper",
                  "controller": "MRController"}
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_NS_STEP_TOL = 1e-6  # ns: a step within this of a whole number of nanoseconds is representable

for _prefix, _uri in NAMESPACES.items():
    ET.register_namespace(_prefix, _uri)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NAMESPACES[prefix]}}}{tag}"


# ---------------------------------------------------------------------------------------------
# What an FMU offers: its modelDescription.xml, read from the zip
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FmuVariable:
    """One ScalarVariable of a modelDescription (the fields the SSP needs).

    Attributes
    ----------
    name : str
        Variable name.
    causality : str
        Its causality.
    type : str
        ``"Real"`` or ``"Integer"``.
    unit : str or None
        Its unit.
    description : str
        Its description.
    """

    name: str
    causality: str
    type: str  # "Real", "Integer", "Boolean", "String", "Enumeration"
    unit: Optional[str]
    description: str = ""


@dataclass(frozen=True)
class FmuInterface:
    """Model name, variables and unit definitions of one FMU.

    Attributes
    ----------
    model_name : str
        The model's name.
    guid : str
        Its GUID.
    variables : dict
        Name -> FmuVariable.
    units : dict
        The unit definitions.
    """

    model_name: str
    guid: str
    variables: dict  # name -> FmuVariable, in modelDescription order
    units: dict  # unit name -> {base unit: exponent} (plus "factor"/"offset" if not 1/0)


def read_fmu_interface(fmu_path) -> FmuInterface:
    """Read ``modelDescription.xml`` from an ``.fmu`` (zip) file.

    Parameters
    ----------
    fmu_path : str or Path
        The FMU.

    Returns
    -------
    FmuInterface
    """
    fmu_path = Path(fmu_path)
    try:
        with zipfile.ZipFile(fmu_path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except FileNotFoundError:
        raise ValueError(f"{fmu_path}: no such FMU") from None
    except (zipfile.BadZipFile, KeyError) as exc:
        raise ValueError(f"{fmu_path}: not an FMU (no modelDescription.xml in a zip: {exc})") from None
    units = {}
    for u in root.iterfind("UnitDefinitions/Unit"):
        base = u.find("BaseUnit")
        exps = {}
        if base is not None:
            for key, value in base.attrib.items():
                if key in _BASE_UNITS:
                    exps[key] = int(value)
                elif key == "factor" and float(value) != 1.0 or key == "offset" and float(value) != 0.0:
                    exps[key] = float(value)
        units[u.get("name")] = exps
    variables = {}
    for sv in root.iterfind("ModelVariables/ScalarVariable"):
        typed = next(iter(sv))
        variables[sv.get("name")] = FmuVariable(sv.get("name"), sv.get("causality", "local"), typed.tag,
                                                typed.get("unit"), sv.get("description", ""))
    return FmuInterface(root.get("modelName"), root.get("guid"), variables, units)


# ---------------------------------------------------------------------------------------------
# The GroundTable FMU with its record
# ---------------------------------------------------------------------------------------------
def with_record(fmu_path, ground_motion, dest) -> Path:
    """Copy a GroundTable FMU to ``dest`` with ``resources/ground_motion.csv`` set to the record.

    Every other member of the zip is copied unchanged (a record already there is replaced).

    Parameters
    ----------
    fmu_path : str or Path
        A GroundTable FMU.
    ground_motion : GroundMotion
        The record.
    dest : str or Path
        The FMU to write.

    Returns
    -------
    Path
        ``dest``.
    """
    fmu_path, dest = Path(fmu_path), Path(dest)
    interface = read_fmu_interface(fmu_path)
    if interface.model_name != GROUND_TABLE_MODEL:
        raise ValueError(f"{fmu_path}: holds model {interface.model_name!r}, not {GROUND_TABLE_MODEL!r}")
    member = f"resources/{gt.RECORD_FILE_NAME}"
    text = record_csv_text(ground_motion)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + ".tmp")
    try:
        with zipfile.ZipFile(fmu_path) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as out:
            for info in src.infolist():
                if info.filename != member:
                    out.writestr(info, src.read(info.filename))
            out.writestr(member, text)
        tmp.replace(dest)
    finally:
        tmp.unlink(missing_ok=True)
    return dest


def build_ground_table_fmu(out_dir, ground_motion=None) -> Path:
    """Build ``GroundTable.fmu`` into ``out_dir`` with a record (default: the benchmark's El
    Centro 1940 NS compressed five times in time, DESIGN.md section 3).

    Uses :func:`cosim.builds.build.build_fmu` (model ``"GroundTable"`` of ``build.FMU_SOURCES``) and
    then writes the record into the FMU's resources (:func:`with_record`).

    Parameters
    ----------
    out_dir : str or Path
        Destination folder.
    ground_motion : GroundMotion, optional
        The record.

    Returns
    -------
    Path
        The FMU written.
    """
    from . import build

    if ground_motion is None:
        from ..scenarios.ground_motions import elcentro

        ground_motion = elcentro().scaled(time_scale=0.2)
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="mrcosim_groundtable_") as tmp:
        base = build.build_fmu(GROUND_TABLE_MODEL, tmp)
        return with_record(base, ground_motion, out_dir / f"{GROUND_TABLE_MODEL}.fmu")


# ---------------------------------------------------------------------------------------------
# The SSP
# ---------------------------------------------------------------------------------------------
FmuPaths = Union[str, Path, Mapping[str, Union[str, Path]]]


def _fmu_paths(fmu_dir_or_paths: FmuPaths, models: Sequence[str]) -> dict:
    """model name -> .fmu path, for the models needed (GroundTable may be missing)."""
    if isinstance(fmu_dir_or_paths, Mapping):
        paths = {str(k): Path(v) for k, v in fmu_dir_or_paths.items()}
    else:
        folder = Path(fmu_dir_or_paths)
        if not folder.is_dir():
            raise ValueError(f"fmu_dir_or_paths = {str(folder)!r}: no such folder (build the FMUs: mr-cosim build)")
        paths = {m: folder / f"{m}.fmu" for m in models if (folder / f"{m}.fmu").is_file()}
    missing = sorted(m for m in models if m not in paths and m != GROUND_TABLE_MODEL)
    if missing:
        raise ValueError(f"fmu_dir_or_paths: no .fmu for model(s) {missing} (build them: mr-cosim build)")
    for m in models:
        if m in paths and not paths[m].is_file():
            raise ValueError(f"fmu_dir_or_paths: {m} -> {str(paths[m])!r}: no such file")
    return paths


def _format_value(var: FmuVariable, value, where: str) -> str:
    if var.type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{where} = {value!r}: must be a finite number")
        return repr(float(value))
    if var.type == "Integer":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
            raise ValueError(f"{where} = {value!r}: must be an integer (the variable is Integer)")
        return str(int(value))
    raise ValueError(f"{where}: variables of type {var.type} cannot be set from an SSP parameter set here")


def _connector(parent, var: FmuVariable, kind: str):
    attrs = {"name": var.name, "kind": kind}
    if var.description:
        attrs["description"] = var.description
    c = ET.SubElement(parent, _q("ssd", "Connector"), attrs)
    typed = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}.get(var.type)
    if typed is None:
        raise ValueError(f"connector {var.name}: type {var.type} is not supported by this export")
    ET.SubElement(c, _q("ssc", typed), {"unit": var.unit} if var.type == "Real" and var.unit else {})


def _unit_elements(parent, names, unit_defs: dict):
    for name in sorted(names):
        u = ET.SubElement(parent, _q("ssc", "Unit"), {"name": name})
        ET.SubElement(u, _q("ssc", "BaseUnit"), {k: (str(v) if isinstance(v, int) else repr(v))
                                                 for k, v in unit_defs[name].items()})


def _xml_bytes(root) -> bytes:
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def _parameter_set(instance: str, values: dict, iface: FmuInterface) -> tuple[bytes, set]:
    root = ET.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": instance})
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    used_units = set()
    for name, value in values.items():
        var = iface.variables[name]
        p = ET.SubElement(params, _q("ssv", "Parameter"), {"name": name})
        attrs = {"value": _format_value(var, value, f"parameters[{instance!r}][{name!r}]")}
        if var.type == "Real" and var.unit:
            attrs["unit"] = var.unit
            used_units.add(var.unit)
        ET.SubElement(p, _q("ssv", var.type), attrs)
    if used_units:
        _unit_elements(ET.SubElement(root, _q("ssv", "Units")), used_units, iface.units)
    return _xml_bytes(root), used_units


def write_ssp(path, fmu_dir_or_paths: FmuPaths, connections: Sequence[Connection],
              parameters: Optional[Mapping[str, Mapping[str, float]]], step_size_s: float, stop_time_s: float,
              ground_motion, *, models: Optional[Mapping[str, str]] = None, start_time_s: float = 0.0,
              system_name: str = "mr_cosim_benchmark") -> Path:
    """Write an SSP 1.0 package of a coupled system (layout in the module docstring).

    Parameters
    ----------
    path : path
        The ``.ssp`` file to write (replaced if it exists).
    fmu_dir_or_paths : folder or mapping
        A folder holding ``<Model>.fmu`` for every model used, or ``{model: path}``.
        ``GroundTable.fmu`` is built (:func:`cosim.builds.build.build_fmu`) if neither provides it.
    connections : sequence of Connection
        The master's connection table, e.g. ``cosim.master.default_connections(3)``; the source
        ``ground.acceleration`` is the output ``acceleration`` of the component ``ground``.
    parameters : mapping
        ``{instance: {variable: value}}`` written to ``resources/<instance>.ssv`` (values of
        parameters, or start values of inputs that no connection drives), with their units.
    step_size_s, stop_time_s : float
        The fixed communication step and the stop time [s] of the default experiment.
    ground_motion : GroundMotion
        The record played by the ``ground`` component (any object with ``dt_s`` and
        ``accel_m_per_s2``), sampled exactly as the master samples it.
    models : mapping, optional
        Instance -> model name; default :data:`DEFAULT_MODELS` for the instances used.
    start_time_s : float
        Start time of the default experiment [s].
    system_name : str
        Name of the SSD and of its system.

    Returns
    -------
    Path of the written ``.ssp``.

    Raises
    ------
    ValueError
        Naming the bad argument: an unknown instance or variable, a connection whose source is
        not an output, whose target is not an input or whose units differ, an input driven
        twice, a parameter that is not a parameter or input, a bad value, a step that is not a
        whole number of nanoseconds (libcosim's clock), a stop time not after the start.
    """
    path = Path(path)
    h = _positive_number("step_size_s", step_size_s, "s")
    if abs(h * 1e9 - round(h * 1e9)) > _NS_STEP_TOL or round(h * 1e9) < 1:
        raise ValueError(f"step_size_s = {step_size_s!r} s: must be a whole number of nanoseconds "
                         "(libcosim's clock counts integer nanoseconds)")
    t0 = _finite_number("start_time_s", start_time_s, "s")
    t1 = _finite_number("stop_time_s", stop_time_s, "s")
    if not t1 > t0:
        raise ValueError(f"stop_time_s = {stop_time_s!r} s: must be > start_time_s = {start_time_s!r} s")
    if not (hasattr(ground_motion, "dt_s") and hasattr(ground_motion, "accel_m_per_s2")):
        raise ValueError(f"ground_motion = {ground_motion!r}: must be a GroundMotion (dt_s, accel_m_per_s2)")
    connections = tuple(connections)
    parameters = {str(k): dict(v) for k, v in (parameters or {}).items()}
    for c in connections:
        if not isinstance(c, Connection):
            raise ValueError(f"connections: {c!r} is not a Connection")

    # instances, in order of first appearance (table, then parameters)
    instances = []
    for c in connections:
        for inst in (c.source_instance, c.target_instance):
            if inst not in instances:
                instances.append(inst)
    for inst in parameters:
        if inst not in instances:
            instances.append(inst)
    model_of = dict(models) if models is not None else {i: DEFAULT_MODELS[i] for i in instances if i in DEFAULT_MODELS}
    unknown = [i for i in instances if i not in model_of]
    if unknown:
        raise ValueError(f"instances {unknown}: no model given (models = {dict(model_of)})")
    ground_instances = [i for i in instances if model_of[i] == GROUND_TABLE_MODEL]

    paths = _fmu_paths(fmu_dir_or_paths, sorted({model_of[i] for i in instances}))
    with tempfile.TemporaryDirectory(prefix="mrcosim_ssp_") as tmp:
        tmp = Path(tmp)
        if ground_instances:
            base = paths.get(GROUND_TABLE_MODEL)
            if base is None:
                from . import build

                base = build.build_fmu(GROUND_TABLE_MODEL, tmp / "base")
            paths[GROUND_TABLE_MODEL] = with_record(base, ground_motion, tmp / f"{GROUND_TABLE_MODEL}.fmu")
        ifaces = {}
        for inst in instances:
            iface = read_fmu_interface(paths[model_of[inst]])
            if INTERCHANGEABLE_MODELS.get(iface.model_name, iface.model_name) != model_of[inst]:
                raise ValueError(f"{inst}: {paths[model_of[inst]]} holds model {iface.model_name!r}, "
                                 f"not {model_of[inst]!r}")
            ifaces[inst] = iface

        _check_connections(connections, ifaces)
        for inst, values in parameters.items():
            for name in values:
                var = ifaces[inst].variables.get(name)
                if var is None or var.causality not in ("parameter", "input"):
                    what = ("no such variable" if var is None
                            else f"causality {var.causality!r}, not a parameter or input")
                    raise ValueError(f"parameters[{inst!r}][{name!r}]: {what} of {model_of[inst]}")
            driven = [f"{inst}.{n}" for n in values if any(c.target == f"{inst}.{n}" for c in connections)]
            if driven:
                raise ValueError(f"parameters: {driven} are driven by a connection")

        # -- the SSD ---------------------------------------------------------------------------
        root = ET.Element(_q("ssd", "SystemStructureDescription"), {"version": "1.0", "name": system_name})
        system = ET.SubElement(root, _q("ssd", "System"), {
            "name": system_name,
            "description": "Exported by mr-cosim from its connection table (cosim.master); "
                           "run with a fixed-step Jacobi master (e.g. libcosim)"})
        elements = ET.SubElement(system, _q("ssd", "Elements"))
        used_units = set()
        ssv_files = {}
        for inst in instances:
            iface = ifaces[inst]
            comp = ET.SubElement(elements, _q("ssd", "Component"), {
                "name": inst, "type": "application/x-fmu-sharedlibrary",
                "source": f"resources/{model_of[inst]}.fmu"})
            conns = ET.SubElement(comp, _q("ssd", "Connectors"))
            bound = parameters.get(inst, {})
            for var in iface.variables.values():
                if var.causality in ("input", "output") or (var.causality == "parameter" and var.name in bound):
                    _connector(conns, var, var.causality)
                    if var.type == "Real" and var.unit:
                        used_units.add(var.unit)
            if bound:
                ssv_name = f"resources/{inst}.ssv"
                ssv_files[ssv_name], _ = _parameter_set(inst, bound, iface)
                bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
                ET.SubElement(bindings, _q("ssd", "ParameterBinding"),
                              {"type": "application/x-ssp-parameter-set", "source": ssv_name})
        links = ET.SubElement(system, _q("ssd", "Connections"))
        for c in connections:
            ET.SubElement(links, _q("ssd", "Connection"), {
                "startElement": c.source_instance, "startConnector": c.source_variable,
                "endElement": c.target_instance, "endConnector": c.target_variable})
        unit_defs = _merged_units(ifaces)
        _unit_elements(ET.SubElement(root, _q("ssd", "Units")), used_units, unit_defs)
        experiment = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                                   {"startTime": repr(t0), "stopTime": repr(t1)})
        annotations = ET.SubElement(experiment, _q("ssd", "Annotations"))
        annotation = ET.SubElement(annotations, _q("ssc", "Annotation"), {"type": OSP_ANNOTATION_TYPE})
        algorithm = ET.SubElement(annotation, _q("osp", "Algorithm"))
        ET.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": repr(h)})

        # -- the zip -----------------------------------------------------------------------------
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(path.name + ".partial")
        try:
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr(SSD_FILE, _xml_bytes(root))
                for model in sorted({model_of[i] for i in instances}):
                    z.write(paths[model], f"resources/{model}.fmu")
                for name, data in ssv_files.items():
                    z.writestr(name, data)
            partial.replace(path)
        finally:
            partial.unlink(missing_ok=True)
    return path


def _positive_number(name, value, unit):
    v = _finite_number(name, value, unit)
    if not v > 0.0:
        raise ValueError(f"{name} = {value!r} {unit}: must be finite and > 0")
    return v


def _finite_number(name, value, unit):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} = {value!r} {unit}: must be a finite number")
    return float(value)


def _check_connections(connections, ifaces):
    targets = set()
    for c in connections:
        src_iface, dst_iface = ifaces[c.source_instance], ifaces[c.target_instance]
        src = src_iface.variables.get(c.source_variable)
        dst = dst_iface.variables.get(c.target_variable)
        if src is None or src.causality != "output":
            raise ValueError(f"connection {c}: {c.source!r} is not an output of {src_iface.model_name}")
        if dst is None or dst.causality != "input":
            raise ValueError(f"connection {c}: {c.target!r} is not an input of {dst_iface.model_name}")
        if src.type != dst.type:
            raise ValueError(f"connection {c}: types differ ({src.type} -> {dst.type})")
        if src.unit != dst.unit:
            raise ValueError(f"connection {c}: units differ ({src.unit} -> {dst.unit}); no conversion is exported")
        if c.target in targets:
            raise ValueError(f"connection {c}: input {c.target!r} is driven by more than one connection")
        targets.add(c.target)


def _merged_units(ifaces) -> dict:
    merged = {}
    for inst, iface in ifaces.items():
        for name, exps in iface.units.items():
            if name in merged and merged[name] != exps:
                raise ValueError(f"unit {name!r}: {inst} defines it as {exps}, another FMU as {merged[name]}")
            merged[name] = exps
    return merged


# ---------------------------------------------------------------------------------------------
# A scenario as an SSP (what `mr-cosim ssp` does)
# ---------------------------------------------------------------------------------------------
def scenario_ssp_inputs(scenario=None) -> dict:
    """Keyword arguments of :func:`write_ssp` (all but ``path`` and ``fmu_dir_or_paths``) for a
    scenario (:mod:`cosim.scenarios.scenario`; default: the default benchmark).

    The ground motion is the scenario's, already scaled (the ``ground`` component's own scales
    are written as 1); the stop time is the scenario's duration, or the motion's length.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: the default benchmark.

    Returns
    -------
    dict
    """
    from ..studies import experiments as ex
    from ..scenarios import scenario as sc
    from ..master import default_connections, select_connections

    s = scenario if scenario is not None else sc.validate(sc.Scenario())
    motion = sc.ground_motion(s)
    params = ex.instance_parameters(s)
    if not params.get("structure"):
        params.pop("structure", None)
    models = ex.instances(s)
    stories = s.damper.stories if s.damper.enabled else (1,)
    connections = select_connections(default_connections(s.structure.stories, with_controller=s.damper.enabled,
                                                         damper_stories=stories), models)
    models = {GROUND: GROUND_TABLE_MODEL, **models}
    params[GROUND] = {"amplitude_scale": 1.0, "time_scale": 1.0}
    duration = s.simulation.duration_s or motion.duration_s
    return dict(connections=connections, parameters=params, step_size_s=s.simulation.step_s,
                stop_time_s=duration, ground_motion=motion, models=models)


def export_scenario_ssp(path, fmu_dir, scenario=None) -> Path:
    """Write the SSP of a scenario (default: the default benchmark) from the FMUs in ``fmu_dir``.

    Parameters
    ----------
    path : str or Path
        The ``.ssp`` to write.
    fmu_dir : str or Path
        Folder of the built FMUs.
    scenario : Scenario, optional
        Default: the default benchmark.

    Returns
    -------
    Path
        ``path``.

    Notes
    -----
    A scenario with an OpenSees structure (``[structure] opensees_script``) carries
    ``OpenSeesStructure.fmu``, built here with the script in its resources
    (:func:`cosim.runs.with_structure_files`); a master that runs it needs openseespy in
    the Python that the pythonfmu FMUs run in.
    """
    if scenario is not None and scenario.structure.opensees_script:
        from ..studies import experiments as ex

        paths = dict(fmu_dir) if isinstance(fmu_dir, Mapping) else {p.stem: p for p in Path(fmu_dir).glob("*.fmu")}
        fmu_dir = ex.with_structure_files(scenario.replace(simulation={"backend": "fmu"}), paths)
    return write_ssp(path, fmu_dir, **scenario_ssp_inputs(scenario))


# ---------------------------------------------------------------------------------------------
# Running an SSP in libcosim (optional dependency: libcosimpy)
# ---------------------------------------------------------------------------------------------
def run_libcosim(ssp_path, record: Sequence[str], stop_time_s: Optional[float] = None,
                 step_size_s: Optional[float] = None, log_level: str = "warning") -> dict:
    """Run an SSP in libcosim (``libcosimpy``) and return the recorded Real variables.

    libcosim's fixed-step algorithm with the step of the SSP's annotation (or ``step_size_s``),
    from the default experiment's start to ``stop_time_s`` (default: its stop time). Values are
    read with a last-value observer after every step: row k is the state at ``t_k = t_0 + k h``,
    k = 1..n (libcosim runs its initialisation inside the first step; no row for ``t_0``).

    Parameters
    ----------
    ssp_path : path
        The ``.ssp`` file.
    record : sequence of str
        ``"instance.variable"`` names (Real variables).
    stop_time_s, step_size_s : float, optional
        Override the default experiment's stop time and the annotation's step [s].
    log_level : str
        libcosim's log level (``"trace"``, ``"debug"``, ``"info"``, ``"warning"``, ``"error"``,
        ``"fatal"``); process-wide. libcosim logs at ``"debug"`` by default, every FMI call.

    The pythonfmu FMUs run their Python in this very interpreter (no libpython preload is
    needed in a Python host); see :func:`run_libcosim_isolated` to run in a child process.

    Returns
    -------
    dict
        ``{"time": ndarray (n,), "instance.variable": ndarray (n,), ...}``.
    """
    import numpy as np
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    levels = {lv.name.lower(): lv for lv in CosimLogLevel}
    if log_level not in levels:
        raise ValueError(f"log_level = {log_level!r}: must be one of {list(levels)}")
    log_output_level(levels[log_level])
    ssp_path = Path(ssp_path)
    with zipfile.ZipFile(ssp_path) as z:
        ssd = ET.fromstring(z.read(SSD_FILE))
    experiment = ssd.find(_q("ssd", "DefaultExperiment"))
    t0 = float(experiment.get("startTime", "0")) if experiment is not None else 0.0
    if stop_time_s is None:
        if experiment is None or experiment.get("stopTime") is None:
            raise ValueError(f"{ssp_path}: no stopTime in the default experiment: give stop_time_s")
        stop_time_s = float(experiment.get("stopTime"))
    if step_size_s is None:
        fixed = ssd.find(f".//{_q('osp', 'FixedStepAlgorithm')}")
        if fixed is None:
            raise ValueError(f"{ssp_path}: no osp:FixedStepAlgorithm annotation: give step_size_s")
        step_size_s = float(fixed.get("baseStepSize"))
        execution = CosimExecution.from_ssp_file(str(ssp_path))
    else:
        execution = CosimExecution.from_ssp_file(str(ssp_path), step_size=round(step_size_s * 1e9))
    n_steps = int(math.floor((stop_time_s - t0) / step_size_s + 1e-9))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    slots = {}
    for port in record:
        inst, var = port.split(".", 1)
        index = execution.slave_index_from_instance_name(inst)
        if index is None:
            raise ValueError(f"record: no component {inst!r} in {ssp_path}")
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        if var not in refs:
            raise ValueError(f"record: no variable {var!r} in component {inst!r}")
        slots.setdefault(index, []).append((port, refs[var]))
    data = {port: np.empty(n_steps) for port in record}
    for k in range(n_steps):
        if not execution.step():
            from libcosimpy._internal import get_last_error_message

            raise RuntimeError(f"libcosim: step {k + 1} (t = {t0 + k * step_size_s:.6g} s) failed: "
                               f"{get_last_error_message()}")
        for index, items in slots.items():
            values = observer.last_real_values(index, [ref for _, ref in items])
            for (port, _), x in zip(items, values):
                data[port][k] = x
    out = {"time": t0 + np.arange(1, n_steps + 1) * step_size_s}
    out.update(data)
    del observer, execution
    return out


_ISOLATED_SCRIPT = """
import json, os, sys
args = json.loads(sys.argv[1])
code = 1
try:
    import numpy as np
    from cosim.builds.ssp import run_libcosim
    out = run_libcosim(args["ssp"], args["record"], args["stop"], args["step"], args["log_level"])
    np.savez(args["out"], **out)
    code = 0
except BaseException as exc:
    sys.stderr.write(f"{type(exc).__name__}: {exc}\\n")
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)  # no exit handlers: pythonfmu 0.7.0's exit path can abort (cosim.builds.fmi_host)
"""


def run_libcosim_isolated(ssp_path, record: Sequence[str], stop_time_s: Optional[float] = None,
                          step_size_s: Optional[float] = None, log_level: str = "warning",
                          timeout_s: float = 600.0) -> dict:
    """:func:`run_libcosim` in a child Python process; same arguments and result.

    The child ends with ``os._exit`` once the results are written: the FMUs' pythonfmu library
    can corrupt memory at process exit (the reason for ``cosim.builds.fmi_host.release_pythonfmu_state``,
    which libcosim does not call), and a host that only runs libcosim should not pay for it.

    Parameters
    ----------
    ssp_path, record, stop_time_s, step_size_s, log_level
        As for :func:`run_libcosim`.
    timeout_s : float
        Limit of the child process [s].

    Returns
    -------
    dict
        As :func:`run_libcosim` returns.

    Raises
    ------
    RuntimeError
        If the child fails (its error message is quoted) or times out.
    """
    import json
    import subprocess
    import sys

    import numpy as np

    with tempfile.TemporaryDirectory(prefix="mrcosim_libcosim_") as tmp:
        out = Path(tmp) / "result.npz"
        args = json.dumps({"ssp": str(Path(ssp_path).resolve()), "record": list(record), "stop": stop_time_s,
                           "step": step_size_s, "log_level": log_level, "out": str(out)})
        try:
            run = subprocess.run([sys.executable, "-c", _ISOLATED_SCRIPT, args], capture_output=True, text=True,
                                 timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"libcosim run of {ssp_path}: no result after {timeout_s} s") from None
        if run.returncode != 0 or not out.is_file():
            tail = "\n".join(run.stderr.strip().splitlines()[-5:])
            raise RuntimeError(f"libcosim run of {ssp_path} failed (exit code {run.returncode}): {tail}")
        with np.load(out) as data:
            return {k: data[k] for k in data.files}
