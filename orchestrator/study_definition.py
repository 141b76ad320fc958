"""A study's definition: the study file, its validation, and what it fixes (model.md section 7).

A study file (studies/*_paper.toml, README "Sensitivity studies") names the
scenario it perturbs, the sampler, the number of samples and seed, the
outputs, the expansion orders and the uncertain inputs (each a dotted
scenario key with a normal or uniform distribution, mean and standard
deviation in the key's own unit). ``load_study`` checks every value, with
orchestrator/scenario.py's Field machinery where a value is a plain scalar,
and raises ScenarioError(path, key, message) before any sample runs.
"""
from __future__ import annotations

import hashlib
import os

from rowsim.components import hull_coefficients
from rowsim.components.stroke import stroke_period

from . import boat, crew as crew_mod, drive_time, scenario as scenario_mod
from .errors import UsageError
from .scenario import Field, ScenarioError, _check_value, shown

OUTPUTS = ("mean_surge_velocity", "energy_ratio")
OUTPUT_UNITS = {"mean_surge_velocity": "m/s", "energy_ratio": "-"}
SAMPLERS = ("monte-carlo", "latin-hypercube", "sobol", "halton")
DISTRIBUTIONS = ("normal", "uniform")
STUDY_KEYS = {"scenario", "sampler", "samples", "seed", "outputs", "orders", "inputs",
              "point", "engine", "crew", "order"}
REQUIRED_KEYS = ("scenario", "sampler", "samples", "seed", "outputs", "orders", "inputs")
INPUT_KEYS = ("name", "key", "distribution", "mean", "std", "unit")
ENGINE_DEFAULTS = {"steps_per_stroke": 50, "transient_strokes": 12, "chunk": 500, "drive": "measured"}
# engine.drive: "measured", the scenario's drive-time law at each sample's rate
# (the paper's model), or "water", each sample's drive time found so that its
# blades slip as the blade law asks (orchestrator/drive_time.batch_run)
DRIVES = drive_time.DRIVES
# Ceilings that keep a hostile or mistyped value from exhausting memory or
# time before anything useful happens (the paper's studies use a small part of
# each): samples drawn up front; a total degree's design matrix of samples x
# terms doubles; a chunk's batched arrays grow with chunk x steps_per_stroke.
MAX_SAMPLES = 10_000_000
MAX_ORDER = 20
MAX_DESIGN_BYTES = 8 * 2**30
ENGINE_MAX = {"steps_per_stroke": 2000, "transient_strokes": 1000, "chunk": 100_000}
MIN_STEPS_PER_STROKE = 10

POSITIVE = "expected a positive integer"
NUMBER = "expected a number, got {value}"
FIELDS = {
    "scenario": Field("str", message="expected a file name"),
    "sampler": Field("choice", choices=SAMPLERS),
    "samples": Field("int", low=0, message=POSITIVE),
    # numpy's seeds (chaospy draws with numpy.random.seed): 0 to 2**32 - 1
    "seed": Field("int", low=0, high=2**32 - 1, allow_equal_low=True, allow_equal_high=True,
                  message="expected an integer from 0 to 4294967295, got {value}"),
}
ENGINE_FIELDS = {"steps_per_stroke": Field("int", low=0, message=POSITIVE),
                 "transient_strokes": Field("int", low=3, message="expected an integer of at least 4"),
                 "chunk": Field("int", low=0, message=POSITIVE),
                 "drive": Field("choice", choices=DRIVES)}
INPUT_FIELDS = {"unit": Field("str", message="expected a string (the input's unit), got {value}"),
                "distribution": Field("choice", choices=DISTRIBUTIONS),
                "mean": Field("float", message=NUMBER), "std": Field("float", message=NUMBER)}
STD = Field("float", low=0)
POINT = Field("float", message="expected a number")


def load_study(path):
    """Read and validate a study file; returns a dict with the scenario loaded.

    The file's values as written, plus ``engine`` with its defaults filled in,
    ``scenario_path`` (absolute), ``scenario_data`` (the validated scenario)
    and ``path``. Every problem raises ScenarioError(path, key, message)
    before any sample runs.
    """
    st = scenario_mod.read_toml(path)
    for key in st:
        if key not in STUDY_KEYS:
            raise ScenarioError(path, key, "unknown key")
    for key in REQUIRED_KEYS:
        if key not in st:
            raise ScenarioError(path, key, "missing key")

    def need(cond, key, msg):
        if not cond:
            raise ScenarioError(path, key, msg)

    def check(value, field, key):          # the value stays as written (30 stays 30, not 30.0)
        _check_value(value, field, path, key)

    for key, field in FIELDS.items():
        check(st[key], field, key)
    need(st["samples"] <= MAX_SAMPLES, "samples", f"at most {MAX_SAMPLES:,} samples, got {shown(st['samples'])}")
    need(isinstance(st["outputs"], list) and st["outputs"] and all(o in OUTPUTS for o in st["outputs"])
         and len(set(st["outputs"])) == len(st["outputs"]),
         "outputs", f"expected a list drawn from {', '.join(OUTPUTS)}, each once")
    need(isinstance(st["orders"], list) and st["orders"] and
         all(_is_int(p) and 1 <= p <= MAX_ORDER for p in st["orders"]),
         "orders", f"expected a list of total degrees from 1 to {MAX_ORDER}")
    need(isinstance(st["inputs"], list) and st["inputs"], "inputs", "expected [[inputs]] tables")
    engine = dict(ENGINE_DEFAULTS)
    need(isinstance(st.get("engine", {}), dict), "engine", "expected a table ([engine])")
    for k, v in st.get("engine", {}).items():
        need(k in ENGINE_DEFAULTS, f"engine.{k}", "unknown key")
        check(v, ENGINE_FIELDS[k], f"engine.{k}")
        if k in ENGINE_MAX:
            need(v <= ENGINE_MAX[k], f"engine.{k}", f"at most {ENGINE_MAX[k]:,}, got {shown(v)}")
        if k == "steps_per_stroke":
            # RK4 steps of a stroke: below about 10 every sample capsizes (the steps
            # straddle the drive's kinks); the default is 50
            need(v >= MIN_STEPS_PER_STROKE, f"engine.{k}", f"at least {MIN_STEPS_PER_STROKE}, got {shown(v)}")
        engine[k] = v
    st["engine"] = engine
    base = os.path.dirname(os.path.abspath(path))
    st["scenario_path"] = os.path.join(base, st["scenario"])
    try:
        sc = scenario_mod.load(st["scenario_path"])
    except ScenarioError as exc:
        raise ScenarioError(path, "scenario", str(exc)) from None
    if "crew" in st:
        sc = _seat_crew(st, sc, base, path, need)
    elif "order" in st:
        raise ScenarioError(path, "order", "an order seats a crew: give crew = CREW.toml")
    if engine["drive"] == "water":
        need("blade_area" in sc["rigging"], "engine.drive",
             f'"water" needs the scenario\'s blade ({st["scenario"]}: rigging.blade_area and '
             "rigging.blade_force_coefficient)")
        need("blade_lift_coefficient" not in sc["rigging"], "engine.drive",
             f'"water" on the batched engine takes the blade law at normal flow ({st["scenario"]} '
             "gives rigging.blade_lift_coefficient)")
        for i, inp in enumerate(st["inputs"]):
            need(not (isinstance(inp, dict) and str(inp.get("key", "")).startswith("technique.drive_time")),
                 f"inputs[{i}].key",
                 'engine.drive = "water" finds each sample\'s drive time; it cannot be an input')
    names, keys = set(), {}
    coefficients = sc["hydrodynamics"].get("coefficients")
    for i, inp in enumerate(st["inputs"]):
        where = f"inputs[{i}]"
        need(isinstance(inp, dict), where, "expected a table")
        for k in inp:
            need(k in INPUT_KEYS, f"{where}.{k}", "unknown key")
        for k in INPUT_KEYS:
            need(k in inp, f"{where}.{k}", "missing key")
        need(isinstance(inp["name"], str) and inp["name"].strip() and inp["name"].isprintable()
             and inp["name"] not in names, f"{where}.name", "expected a unique, printable, non-empty name")
        names.add(inp["name"])
        for k, field in INPUT_FIELDS.items():
            check(inp[k], field, f"{where}.{k}")
        check(inp["std"], STD, f"{where}.std")
        # a spread lost in the mean's rounding (std 5 beside a mean of 1e20)
        # draws identical samples, and no expansion can be fitted to them
        need(inp["std"] >= 1e-9 * abs(inp["mean"]), f"{where}.std",
             f"{shown(inp['std'])} is too small beside the mean {shown(inp['mean'])} for the samples "
             "to differ (at least 1e-9 of it)")
        spec = scenario_mod._spec_for(str(inp["key"]).split("."))
        need(isinstance(inp["key"], str) and isinstance(spec, Field) and spec.kind == "float",
             f"{where}.key", f"{shown(inp['key'])} names no numeric scenario value")
        need(inp["key"] not in keys, f"{where}.key", f"{inp['key']} is inputs[{keys.get(inp['key'])}]'s key too")
        # a key a seated crew replaces seat by seat (crew.REPLACED) moves nothing
        need("crew" not in st or inp["key"] not in crew_mod.REPLACED, f"{where}.key",
             f"the crew file sets {inp['key']} seat by seat, so the boat file's value moves "
             f"nothing: vary {crew_mod.REPLACED.get(inp['key'])}")
        keys[inp["key"]] = i
        if coefficients:
            need(inp["key"] not in hull_coefficients.RECORD_KEYS + hull_coefficients.OPTIONAL_RECORD_KEYS,
                 f"{where}.key", f"the scenario's hull coefficient file was computed for one "
                                 f"{inp['key']}: vary it in a scenario without hydrodynamics.coefficients "
                                 "(the strip estimates), or compute a file per value (rowsim hull)")
        try:
            scenario_mod.with_overrides(sc, [f"{inp['key']}={inp['mean']!r}"], st["scenario_path"])
        except ScenarioError as exc:
            raise ScenarioError(path, f"{where}.key", exc.message if exc.key == inp["key"] else str(exc)) from None
        if coefficients and inp["key"] == "technique.cadence":
            table = scenario_mod.read_coefficients(coefficients, coefficients)
            need(not boat.outside_table(table, stroke_period(inp["mean"])), f"{where}.mean",
                 boat.table_refusal(table, coefficients, shown(inp["mean"])))
    point = st.get("point", {})
    need(isinstance(point, dict), "point", "expected a table of input name = value")
    by_name = {inp["name"]: inp["key"] for inp in st["inputs"]}
    for k, v in point.items():
        need(k in names, f"point.{k}", "names no input")
        check(v, POINT, f"point.{k}")
        try:                                  # a value the scenario itself would take
            scenario_mod.with_overrides(sc, [f"{by_name[k]}={v!r}"], st["scenario_path"])
        except ScenarioError as exc:
            raise ScenarioError(path, f"point.{k}", exc.message) from None
    from .pce import n_terms
    biggest = max(st["orders"])
    terms = n_terms(len(st["inputs"]), biggest)
    need(st["samples"] > terms, "samples",
         f"{st['samples']} samples cannot fit an order-{biggest} expansion of {terms:,} terms")
    need(st["samples"] * terms * 8 <= MAX_DESIGN_BYTES, "orders",
         f"an order-{biggest} expansion of {terms:,} terms over {st['samples']:,} samples needs a "
         f"{st['samples'] * terms * 8 / 2**30:.0f} GiB design matrix (at most "
         f"{MAX_DESIGN_BYTES / 2**30:.0f} GiB)")
    st["scenario_data"] = sc
    st["path"] = str(path)
    return st


def _seat_crew(st, sc, base, path, need):
    """The scenario with the study's ``crew`` file (relative to the study)
    seated in ``order`` (the rowers' names bow first; default the crew
    file's order), as ``rowsim simulate --crew`` seats it (api.seat_crew):
    each seat's mass, stature, peak force and curve the crew's, the crew's
    cadence if it gives one. Adds ``crew_path`` and ``crew_files`` (the crew
    file and its curve files, which the fingerprint reads) and ``crew_order``
    (the names seated, bow first) to ``st``."""
    need(isinstance(st["crew"], str) and st["crew"], "crew", "expected a file name")
    order = st.get("order")
    need(order is None or (isinstance(order, list) and order
                           and all(isinstance(n, str) and "," not in n for n in order)),
         "order", "expected the rowers' names, bow first, one a string")
    st["crew_path"] = os.path.join(base, st["crew"])
    # checked as simulate --crew checks it: one rower a seat, the sides, each
    # rower's reach at their arc and the crew's cadence in this boat
    crew = crew_mod.load_checked(st["crew_path"], sc, st["scenario_path"])
    try:
        idx = crew_mod.parse_order(crew, ",".join(order)) if order else list(range(len(crew.rowers)))
        crew_mod.check_order(sc, crew, idx, given=order is not None)
    except UsageError as exc:
        said = str(exc).removeprefix("--order: ").replace("; give --order", "; give order = [names, bow first]")
        raise ScenarioError(path, "order", said) from None
    st["crew_order"] = [crew.names[i] for i in idx]
    st["crew_files"] = [st["crew_path"]] + sorted({p for r in crew.rowers if r.curve is not None
                                                   for p in ([c.path for c in r.oarlock_curves]
                                                             if r.oarlock_curves else [r.curve.path])})
    return crew_mod.crew_scenario(sc, crew, idx)


def _is_int(v):
    return isinstance(v, int) and not isinstance(v, bool)


def distributions(st):
    """(distribution, mean, std) of every input, in the inputs' order."""
    return [(i["distribution"], float(i["mean"]), float(i["std"])) for i in st["inputs"]]


def fingerprint(st):
    """Hash of everything that determines the samples and their results:
    the study file's and the scenario file's bytes, and a crew's (its file
    and its curve files)."""
    parts = []
    for p in [st["path"], st["scenario_path"], *st.get("crew_files", ())]:
        with open(p, "rb") as fh:
            parts.append(fh.read())
    return hashlib.sha256(b"\0".join(parts)).hexdigest()


def public(st):
    """The study as recorded beside its results (JSON-ready: without the loaded scenario)."""
    return {k: v for k, v in st.items() if k != "scenario_data"}
