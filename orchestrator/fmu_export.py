"""The boat as one FMU: an FMI 2.0 co-simulation container of the four units.

For importers without SSP support. ``export_fmu`` writes a single .fmu
holding the four units' FMUs (as in the boat's SSP: the scenario's
coefficient file inside the Hydrodynamics FMU), their connections
(orchestrator/cosim.py ``connections``) and fmpy's container runtime
(fmpy/container_fmu: a compiled FMI 2.0/3.0 FMU that instantiates nested
FMUs from its resources, steps them at a fixed internal step and moves the
connected values between them, as described by resources/container.json).

fmpy's own ``create_container_fmu`` is not used as a whole: it rewrites the
modelDescription.xml with fmpy's writer, which here drops the units and the
ModelStructure and would write the container for every platform fmpy ships,
while the nested Python FMUs are built for this one. rowsim writes the
modelDescription.xml itself (SI units, ModelStructure, checked with fmpy's
validator) and lets fmpy write container.json (``write_configuration``), so
the configuration format stays the one the shipped runtime reads.

The runtime of fmpy 0.3.32 reads its i-th configured variable under value
reference i + 1 (0 is its time), while fmpy's own writer numbers them from
0, which shifts every value by one variable (found here: each output read
its neighbour's value); the boat FMU numbers its variables from 1. fmpy
0.3.32 also writes an FMI 2.0 connection's type as "Real", which the runtime
refuses (it reads the FMI 3.0 names, "Float64"): ``_fix_connection_types``.

The runtime couples the units itself (a fixed-step scheme of its own with
the units' outputs moved along the connections), not with rowsim's master:
measured on the LW1x at 10 ms, V_X over strokes 12-26 of the race is
0.031 % below rowsim's Jacobi master's.

Variables of the boat FMU:

- parameters: every scenario value a unit takes, by its dotted key
  (``technique.cadence``; one container parameter feeds every unit that has
  it, so a shared key has one value), and the hull's initial state
  ``initial.*``; start values the scenario's;
- outputs: the hull's pose and velocities (``Hull.surge`` ...
  ``Hull.angular_velocity_boat_z``; relative to the water: with a current
  ``environment.current_speed`` C the course position is surge + C t), the
  oars' force and moment on the boat
  and each oarlock's force (``Oars.oarlock_force_K_x``), the
  hydrodynamics' resistance, its wave term and the wetted area.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
import zipfile
import xml.etree.ElementTree as ET

from rowsim.components.fmi.adapter import AXES

from . import cosim, fmu_build
from .boat import Boat
from .output import replacing

MODEL_IDENTIFIER = "container_fmu"      # the shipped runtime's library name
PLATFORM = "linux64"                    # where the nested Python FMUs are built


def outputs(n_oarlocks):
    """(unit, variable) of every output the boat FMU exposes."""
    out = [("Hull", n) for n in cosim.HULL_STATE]
    out += [("Hull", f"{v}_{a}") for v in ("velocity_boat", "angular_velocity_boat") for a in AXES]
    out += [("Oars", f"{v}_{a}") for v in ("force", "moment") for a in AXES]
    out += [("Oars", f"oarlock_force_{k}_{a}") for k in range(1, n_oarlocks + 1) for a in AXES]
    out += [("Hydrodynamics", "resistance"), ("Hydrodynamics", "wave_resistance"),
            ("Hydrodynamics", "wetted_area")]
    return out


def _runtime():
    import fmpy.container_fmu
    lib = os.path.join(os.path.dirname(fmpy.container_fmu.__file__), "binaries", "x86_64-linux",
                       "container_fmu.so")
    if not os.path.exists(lib):
        raise RuntimeError(f"fmpy's container runtime is missing ({lib}); fmpy >= 0.3.32 ships it")
    return lib


def _model_description(name, guid, step, params, outs, unit_of):
    root = ET.Element("fmiModelDescription", fmiVersion="2.0", modelName=name, guid=guid,
                      description=f"rowsim boat {name}: the Rowers, Oars, Hull and Hydrodynamics "
                                  "FMUs and their connections in one co-simulation FMU "
                                  f"(fmpy container, internal step {step!r} s)",
                      generationTool="rowsim export-fmu", variableNamingConvention="structured",
                      numberOfEventIndicators="0", author="rowsim", license="MIT")
    ET.SubElement(root, "CoSimulation", modelIdentifier=MODEL_IDENTIFIER, needsExecutionTool="true",
                  canHandleVariableCommunicationStepSize="true",
                  canNotUseMemoryManagementFunctions="true")
    units = sorted({unit_of[k] for k in list(params) + outs if unit_of.get(k) not in (None, "", "1")})
    ud = ET.SubElement(root, "UnitDefinitions")
    for u in units:
        ET.SubElement(ud, "Unit", name=u)
    mv = ET.SubElement(root, "ModelVariables")
    vr = 1        # the runtime keeps value reference 0 for the time: its i-th variable is vr i + 1
    for pname, (typ, value) in params.items():
        sv = ET.SubElement(mv, "ScalarVariable", name=pname, valueReference=str(vr),
                           causality="parameter", variability="fixed", initial="exact",
                           description=f"scenario value {pname}")
        te = ET.SubElement(sv, typ, start=repr(float(value)) if typ == "Real" else str(value))
        if typ == "Real" and unit_of.get(pname) not in (None, "", "1"):
            te.set("unit", unit_of[pname])
        vr += 1
    first_output = vr
    for key in outs:
        unit, var = key
        sv = ET.SubElement(mv, "ScalarVariable", name=f"{unit}.{var}", valueReference=str(vr),
                           causality="output", variability="continuous", initial="calculated",
                           description=f"{unit}'s output {var}")
        te = ET.SubElement(sv, "Real")
        if unit_of.get(key) not in (None, "", "1"):
            te.set("unit", unit_of[key])
        vr += 1
    ms = ET.SubElement(root, "ModelStructure")
    for tag in ("Outputs", "InitialUnknowns"):
        el = ET.SubElement(ms, tag)
        for i in range(first_output, vr):
            ET.SubElement(el, "Unknown", index=str(i))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def export_fmu(boat: Boat, out, fmu_dir=None, step=cosim.DEFAULT_STEP, parallel=False):
    """Write the boat as one FMI 2.0 co-simulation FMU ``out``; returns ``out``.

    ``step``: the container's fixed internal step, s (an importer's
    communication step must be a whole multiple of it; 10 ms by default,
    not rounded to the stroke period so that a 10 ms importer always fits);
    ``parallel``: let the runtime step the units in parallel threads.
    """
    from fmpy import read_model_description
    from fmpy.container_fmu import write_configuration
    from fmpy.container_fmu.config import Component, Configuration, Connection

    tmp = tempfile.mkdtemp(prefix="rowsim-boatfmu-")
    try:
        paths = cosim.unit_fmus(boat, fmu_dir, tmp)
        values = cosim.parameter_values(boat, paths)
        mds = {u: read_model_description(paths[u], validate=False) for u in cosim.UNITS}
        var = {u: {v.name: v for v in md.modelVariables} for u, md in mds.items()}
        unit_of = {}
        for u in cosim.UNITS:
            for v in mds[u].modelVariables:
                unit_of[(u, v.name)] = v.unit
                if v.causality == "parameter":
                    unit_of.setdefault(v.name, v.unit)
        n_oar = boat.oars.oarlock_position.shape[0]
        outs = outputs(n_oar)
        name = boat.scenario["boat"]["name"]
        guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"rowsim:{name}:{sorted(values.items())}:{step}")) + "}"

        stage = os.path.join(tmp, "stage")
        os.makedirs(os.path.join(stage, "binaries", PLATFORM))
        shutil.copy(_runtime(), os.path.join(stage, "binaries", PLATFORM, MODEL_IDENTIFIER + ".so"))
        for u in cosim.UNITS:
            with zipfile.ZipFile(paths[u]) as z:
                z.extractall(os.path.join(stage, "resources", _stem(paths[u])))
        with open(os.path.join(stage, "modelDescription.xml"), "wb") as fh:
            fh.write(_model_description(name, guid, step, values, outs, unit_of))
        md = read_model_description(stage, validate=False)
        md.coSimulation.fixedInternalStepSize = float(step)
        container_vars = md.modelVariables

        components = [Component(u, _FmuPath(paths[u]), mds[u]) for u in cosim.UNITS]
        comp = dict(zip(cosim.UNITS, components))
        mappings = {}
        for i, (pname, (typ, value)) in enumerate(values.items()):
            cv = container_vars[i]     # start: the XML's text, as the runtime reads it
            cv.start = repr(float(value)) if typ == "Real" else str(value)
            mappings[cv] = [(comp[u], var[u][pname]) for u in cosim.UNITS
                            if pname in var[u] and var[u][pname].causality == "parameter"]
        for cv, (u, vname) in zip(container_vars[len(values):], outs):
            cv.start = None
            mappings[cv] = [(comp[u], var[u][vname])]
        grouped = {}
        for su, sn, eu, en in cosim.connections(n_oar):
            grouped.setdefault((su, eu), ([], []))
            grouped[(su, eu)][0].append(var[su][sn])
            grouped[(su, eu)][1].append(var[eu][en])
        connections = [Connection(comp[su], starts, comp[eu], ends)
                       for (su, eu), (starts, ends) in grouped.items()]
        config = Configuration(parallelDoStep=bool(parallel), modelDescription=md,
                               components=components, connections=connections,
                               variableMappings=mappings)
        write_configuration(config, os.path.join(stage, "resources", "container.json"))
        _fix_connection_types(os.path.join(stage, "resources", "container.json"))
        with replacing(out) as tmp_out, zipfile.ZipFile(tmp_out, "w", zipfile.ZIP_DEFLATED) as z:
            for folder, _, files in os.walk(stage):
                for f in sorted(files):
                    full = os.path.join(folder, f)
                    z.write(full, os.path.relpath(full, stage))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def _stem(path):
    return os.path.splitext(os.path.basename(path))[0]


class _FmuPath(str):
    """A file name that is also what fmpy's write_configuration reads (``.stem``)."""

    @property
    def stem(self):
        return _stem(self)


def _fix_connection_types(path):
    """fmpy 0.3.32 writes an FMI 2.0 connection's type as "Real" (the model
    description's name), its runtime reads the FMI 3.0 names of the variables'
    mappings: write them the same way."""
    with open(path) as fh:
        data = json.load(fh)
    names = {"Real": "Float64", "Integer": "Int32"}
    for c in data["connections"]:
        c["variableType"] = names.get(c["variableType"], c["variableType"])
    with open(path, "w") as fh:
        json.dump(data, fh, indent=1)
