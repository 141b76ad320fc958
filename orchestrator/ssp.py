"""System descriptions in SSP 1.0 (System Structure and Parameterization).

An .ssp archive holds SystemStructure.ssd and the FMUs it names (under
resources/). The .ssd lists the components (one FMU each), their
connectors (with units), the connections between them and the parameter
values bound to each component: SSP ParameterValues files (.ssv,
``ssd:ParameterBinding source="resources/NAME.ssv"``, applied in order) and
inline values (applied after them). A value in an .ssv file applies to the
component's parameter of that name where it has one (one set can hold a
whole scenario and be bound to every unit); orchestrator/master.py refuses
an .ssv value that no component binding it can take.

Named parameter sets (variants): besides SystemStructure.ssd, the default,
an archive may hold further .ssd files in its root, SSP's variants of the
system; ``read(path, parameter_set=NAME)`` reads NAME.ssd (or
SystemStructure.ssd if NAME is the set it binds). rowsim's export writes a
variant per named set, each binding resources/NAME.ssv.

``write`` and ``read`` are generic: nothing here knows about boats
(orchestrator/cosim.py builds the boat's description).
"""
from __future__ import annotations

import math
import os
import shutil
import tempfile
import zipfile
import zlib
import xml.etree.ElementTree as ET

from dataclasses import dataclass, field

from .errors import InputError  # noqa: F401 (raised here, and importable from here)
from .output import replacing

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)
SSD = "SystemStructure.ssd"
TYPES = ("Real", "Integer", "Boolean", "String")




@dataclass
class Connector:
    name: str
    kind: str            # input, output, parameter
    type: str = "Real"
    unit: str | None = None


@dataclass
class ParameterBinding:
    """An ``ssd:ParameterBinding`` whose values are in an .ssv file of the archive."""
    source: str                                   # path inside the archive, e.g. resources/default.ssv
    parameters: dict = field(default_factory=dict)  # name -> (type, value); filled by read()
    name: str | None = None                       # the ssv:ParameterSet's name


@dataclass
class Component:
    name: str
    source: str                                   # path inside the archive, e.g. resources/X.fmu
    connectors: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)  # inline values: name -> (type, value)
    bindings: list = field(default_factory=list)    # ParameterBinding, applied before the inline values

    def bound_values(self):
        """Every value bound to the component, {name: (type, value)}: the .ssv
        files' (read() fills them) in order, then the inline ones. A shared
        set may hold names the component's FMU lacks (the master skips them)."""
        out = {}
        for b in self.bindings:
            out.update(b.parameters)
        out.update(self.parameters)
        return out


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str


@dataclass
class System:
    name: str
    components: list
    connections: list
    start_time: float = 0.0
    stop_time: float | None = None
    annotations: dict = field(default_factory=dict)  # rowsim's own keys (step, master, ...)

    def component(self, name):
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)


def q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


DEFAULT_SET = "default"


def _value_text(typ, value):
    if typ == "Real":
        return repr(float(value))
    if typ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _add_parameters(parent, parameters):
    params = ET.SubElement(parent, q("ssv", "Parameters"))
    for name, (typ, value) in parameters.items():
        pe = ET.SubElement(params, q("ssv", "Parameter"), name=name)
        ET.SubElement(pe, q("ssv", typ), value=_value_text(typ, value))


def ssv_xml(name, parameters) -> bytes:
    """An SSP ParameterValues file (.ssv): one ssv:ParameterSet ``name``."""
    root = ET.Element(q("ssv", "ParameterSet"), version="1.0", name=name)
    _add_parameters(root, parameters)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def parse_ssv(data: bytes, file, element):
    """(name, {parameter: (type, value)}) of an .ssv file; errors name ``file`` and ``element``."""
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise InputError(file, element, f"not well-formed XML ({exc})") from None
    if root.tag != q("ssv", "ParameterSet"):
        raise InputError(file, element, "root element is not ssv:ParameterSet "
                                        f"(namespace {NS['ssv']})")
    if not root.get("name"):
        raise InputError(file, element, "ssv:ParameterSet needs a name attribute")
    return root.get("name"), _parse_parameters(root.findall("ssv:Parameters/ssv:Parameter", NS),
                                               file, element)


def _parse_parameters(elements, file, where):
    out = {}
    for pe in elements:
        pname = pe.get("name")
        if not pname:
            raise InputError(file, f"{where}: ssv:Parameter", "needs a name attribute")
        for t in TYPES:
            ve = pe.find(f"ssv:{t}", NS)
            if ve is not None:
                out[pname] = (t, _number(ve.get("value"), t, file, f"{where}: {pname}"))
                break
        else:
            raise InputError(file, f"{where}: {pname}", "parameter has no supported value type")
    return out


def to_xml(system: System) -> bytes:
    root = ET.Element(q("ssd", "SystemStructureDescription"), version="1.0", name=system.name)
    sysel = ET.SubElement(root, q("ssd", "System"), name=system.name)
    elements = ET.SubElement(sysel, q("ssd", "Elements"))
    for c in system.components:
        ce = ET.SubElement(elements, q("ssd", "Component"), name=c.name, source=c.source,
                           type="application/x-fmu-sharedlibrary")
        if c.connectors:
            cons = ET.SubElement(ce, q("ssd", "Connectors"))
            for k in c.connectors:
                ke = ET.SubElement(cons, q("ssd", "Connector"), name=k.name, kind=k.kind)
                te = ET.SubElement(ke, q("ssc", k.type))
                if k.unit:
                    te.set("unit", k.unit)
        if c.parameters or c.bindings:
            pbs = ET.SubElement(ce, q("ssd", "ParameterBindings"))
            for b in c.bindings:
                ET.SubElement(pbs, q("ssd", "ParameterBinding"), source=b.source)
            if c.parameters:
                pb = ET.SubElement(pbs, q("ssd", "ParameterBinding"))
                pv = ET.SubElement(pb, q("ssd", "ParameterValues"))
                ps = ET.SubElement(pv, q("ssv", "ParameterSet"), version="1.0",
                                   name=f"{c.name}_parameters")
                _add_parameters(ps, c.parameters)
    conns = ET.SubElement(sysel, q("ssd", "Connections"))
    for k in system.connections:
        ET.SubElement(conns, q("ssd", "Connection"), startElement=k.start_element,
                      startConnector=k.start_connector, endElement=k.end_element,
                      endConnector=k.end_connector)
    if system.annotations:
        ann = ET.SubElement(sysel, q("ssc", "Annotations"))
        a = ET.SubElement(ann, q("ssc", "Annotation"), type="org.rowsim.cosimulation")
        for k, v in system.annotations.items():
            ET.SubElement(a, "setting", name=k, value=str(v))
    de = ET.SubElement(root, q("ssd", "DefaultExperiment"), startTime=repr(float(system.start_time)))
    if system.stop_time is not None:
        de.set("stopTime", repr(float(system.stop_time)))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _set_files(systems):
    """{archive path: .ssv bytes} of the bindings of ``systems`` (one file per source)."""
    out = {}
    for system in systems:
        for c in system.components:
            for b in c.bindings:
                data = ssv_xml(b.name or os.path.splitext(os.path.basename(b.source))[0], b.parameters)
                if out.setdefault(b.source, data) != data:
                    raise ValueError(f"two different parameter sets written to {b.source}")
    return out


def write(path, system: System, files: dict, variants=None):
    """Write the .ssp archive ``path``: the .ssd, ``files`` {archive path: local
    file}, the .ssv file of every parameter binding, and ``variants``
    {name: System} as NAME.ssd beside SystemStructure.ssd."""
    variants = dict(variants or {})
    for name in variants:
        if not name or name + ".ssd" == SSD or "/" in name:
            raise ValueError(f"bad variant name {name!r}")
    with replacing(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD, to_xml(system))
        for name, v in variants.items():
            z.writestr(f"{name}.ssd", to_xml(v))
        for arc, data in _set_files([system, *variants.values()]).items():
            z.writestr(arc, data)
        for arc, local in files.items():
            z.write(local, arc)


def _number(text, typ, file, element):
    try:
        if typ == "Real":
            return float(text)
        if typ == "Integer":
            return int(text)
        if typ == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError(text)
            return text in ("true", "1")
        return text
    except (TypeError, ValueError):
        raise InputError(file, element, f"{text!r} is not a valid {typ}") from None


def parse(data: bytes, file="SystemStructure.ssd") -> System:
    """A System from .ssd XML; errors name the file and the element."""
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise InputError(file, SSD, f"not well-formed XML ({exc})") from None
    if root.tag != q("ssd", "SystemStructureDescription"):
        raise InputError(file, SSD, "root element is not ssd:SystemStructureDescription")
    sysel = root.find("ssd:System", NS)
    if sysel is None:
        raise InputError(file, "ssd:System", "missing")
    comps = []
    for ce in sysel.findall("ssd:Elements/ssd:Component", NS):
        name, source = ce.get("name"), ce.get("source")
        if not name or not source:
            raise InputError(file, "ssd:Component", "needs name and source attributes")
        c = Component(name, source)
        for ke in ce.findall("ssd:Connectors/ssd:Connector", NS):
            typ = next((t for t in TYPES if ke.find(f"ssc:{t}", NS) is not None), "Real")
            te = ke.find(f"ssc:{typ}", NS)
            c.connectors.append(Connector(ke.get("name"), ke.get("kind"), typ,
                                          te.get("unit") if te is not None else None))
        for pb in ce.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            if pb.get("source"):
                c.bindings.append(ParameterBinding(pb.get("source")))
                continue
            for ps in pb.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
                for pname, value in _parse_parameters(ps.findall("ssv:Parameters/ssv:Parameter", NS),
                                                      file, name).items():
                    c.parameters[pname] = value
        comps.append(c)
    if not comps:
        raise InputError(file, "ssd:Elements", "the system has no components")
    names = [c.name for c in comps]
    conns = []
    for ke in sysel.findall("ssd:Connections/ssd:Connection", NS):
        k = Connection(ke.get("startElement"), ke.get("startConnector"),
                       ke.get("endElement"), ke.get("endConnector"))
        for el in (k.start_element, k.end_element):
            if el not in names:
                raise InputError(file, f"connection {k.start_element}.{k.start_connector} -> "
                                       f"{k.end_element}.{k.end_connector}",
                                 f"no component named {el!r}")
        conns.append(k)
    s = System(sysel.get("name") or root.get("name") or "system", comps, conns)
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        s.start_time = _time(de, "startTime", "0.0", file)
        if de.get("stopTime") is not None:
            s.stop_time = _time(de, "stopTime", None, file)
    for a in sysel.findall("ssc:Annotations/ssc:Annotation", NS):
        if a.get("type") == "org.rowsim.cosimulation":
            for st in a.findall("setting"):
                s.annotations[st.get("name")] = st.get("value")
    return s


def _time(de, name, default, file):
    v = _number(de.get(name, default), "Real", file, f"ssd:DefaultExperiment {name}")
    if not math.isfinite(v):
        raise InputError(file, f"ssd:DefaultExperiment {name}", f"must be finite, got {v!r}")
    return v


def variant_names(names):
    """Names of the variant .ssd files among an archive's ``names`` (without .ssd)."""
    return sorted(n[:-4] for n in names if n.endswith(".ssd") and "/" not in n and n != SSD)


def parameter_sets(path):
    """The named parameter sets of an archive: the default set's name first, then the variants."""
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        default = _bound_set_names(parse(z.read(SSD), path), z, names, path) if SSD in names else []
    return default[:1] + [n for n in variant_names(names) if n not in default[:1]]


def _bound_set_names(system, z, names, path):
    out = []
    for c in system.components:
        for b in c.bindings:
            if b.source in names:
                n, _ = parse_ssv(z.read(b.source), path, b.source)
                if n not in out:
                    out.append(n)
    return out


# what reading a damaged zip archive raises: a bad header or central directory,
# a corrupt deflate stream, a cut-off member, an unsupported method, encryption
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError)


def read(path, parameter_set=None):
    """(System, folder): the archive's description and where it was unpacked.

    ``parameter_set``: None or the default set's name for SystemStructure.ssd,
    else the variant NAME.ssd. Every component's FMU and every bound .ssv
    file is checked to be in the archive, and the bindings' values are read
    into them. The caller removes the folder (``shutil.rmtree``) when done.
    A damaged archive or one that cannot be unpacked raises InputError.
    """
    try:
        return _read(path, parameter_set)
    except ZIP_ERRORS as exc:
        raise InputError(path, None, f"damaged SSP archive ({type(exc).__name__}: {str(exc)[:200]})") from None
    except OSError as exc:
        raise InputError(path, None, f"cannot read or unpack the archive ({exc.strerror or exc})") from None


def _read(path, parameter_set):
    if not os.path.exists(path):
        raise InputError(path, None, "no such file")
    if not zipfile.is_zipfile(path):
        raise InputError(path, None, "not an SSP archive (not a zip file)")
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        if SSD not in names:
            raise InputError(path, SSD, "missing from the archive")
        ssd = SSD
        if parameter_set is not None and parameter_set + ".ssd" in names and "/" not in parameter_set:
            ssd = parameter_set + ".ssd"
        system = parse(z.read(ssd), path)
        if parameter_set is not None and ssd == SSD and \
                parameter_set not in _bound_set_names(system, z, names, path):
            sets = ", ".join(parameter_sets(path)) or "none"
            raise InputError(path, f"parameter set {parameter_set!r}",
                             f"not in the archive (its sets: {sets})")
        for c in system.components:
            if c.source not in names:
                raise InputError(path, f"{c.name} ({c.source})", "FMU named by the component is not in the archive")
        sets = {}
        for c in system.components:
            for b in c.bindings:
                if b.source not in names:
                    raise InputError(path, f"{c.name}: ssd:ParameterBinding source={b.source!r}",
                                     "parameter file is not in the archive")
                if b.source not in sets:
                    sets[b.source] = parse_ssv(z.read(b.source), path, b.source)
                b.name, values = sets[b.source]
                b.parameters = dict(values)
        folder = tempfile.mkdtemp(prefix="rowsim-ssp-")
        try:
            z.extractall(folder)
        except Exception:
            shutil.rmtree(folder, ignore_errors=True)
            raise
    system.ssd = ssd
    return system, folder
