"""The FMI boundary under hostile calls (issue 15, item 5).

Each of the five FMUs, under fmpy in a forked child (so that a crash is seen
as a crash, not as the end of the test run), meets: doStep before
initialisation; a zero, negative and NaN step; NaN and inf inputs; a step
after a failed one; a parameter set after initialisation (the value ignored,
the reason logged, the next step refused); parameters out of their physical
range (logged at status error when initialising, naming the variable, and
every step refused); a getFMUstate/setFMUstate round trip over three steps,
also across a failed step, continuing bit for bit. Each refusal is an error
status (fmi2Discard from doStep) with a message in the FMU's log, never
fmi2Fatal (pythonfmu's status for an exception, after which freeing the
instance can crash the process) and never a crash; rowsim's
master turns a refused step into one line naming the unit, the time and the
status (and what the unit logged).
"""
import json
import math
import os
import zipfile

import pytest

UNITS = ("Hull", "Rowers", "Oars", "Hydrodynamics", "Environment")


# a parameter of each unit and a value outside its physical range (scenario schema)
BAD = {"Hull": ("hull.mass", -1.0), "Rowers": ("crew.stature", -1.0),
       "Oars": ("rigging.oar_length", math.inf), "Hydrodynamics": ("water.density", 0.0),
       "Environment": ("environment.wind_speed", -1.0)}


def abuse(fmu_path, folder, unit):
    """{case: (outcome, last logged message)} of every hostile call on one FMU."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    from rowsim.master import _logging_callbacks
    md = read_model_description(fmu_path, validate=False)
    out = {}

    def fresh(name):
        d = os.path.join(folder, name)
        zipfile.ZipFile(fmu_path).extractall(d)
        logs = []
        f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        cb = _logging_callbacks(logs)
        f.instantiate(callbacks=cb, loggingOn=True)
        f._keep = cb
        return f, logs

    def call(fn):
        try:
            fn()
            return "ok"
        except Exception as exc:                    # fmpy's FMICallException: the status
            return str(exc).split("(")[-1].strip(").")      # "... status 2 (discard)." -> discard

    def init(f):
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()

    ins = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    pars = [v.valueReference for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"]

    f, logs = fresh("before-init")
    out["doStep before initialisation"] = (call(lambda: f.doStep(0.0, 0.01)), logs[-1:])
    for name, h in (("zero step", 0.0), ("negative step", -0.01), ("NaN step", math.nan)):
        f, logs = fresh(name.replace(" ", "-"))
        init(f)
        out[name] = (call(lambda: f.doStep(0.0, h)), logs[-1:])
    for name, x in (("NaN inputs", math.nan), ("inf inputs", math.inf)):
        if ins:
            f, logs = fresh(name.replace(" ", "-"))
            init(f)
            f.setReal(ins, [x] * len(ins))
            out[name] = (call(lambda: f.doStep(0.0, 0.01)), logs[-1:])
            out[f"step after {name}"] = (call(lambda: f.doStep(0.01, 0.01)), logs[-1:])
    names = {v.valueReference: v.name for v in md.modelVariables}
    for which, vr in (("first", pars[0]), ("last", pars[-1])):    # the hull's last: initial.*
        f, logs = fresh(f"param-after-init-{which}")
        init(f)
        # accepted by fmi2SetReal (an exception would be pythonfmu's fmi2Fatal), the
        # value ignored, the reason logged at status error, the next step refused
        said = call(lambda: f.setReal([vr], [1.0]))
        out[f"parameter after initialisation ({names[vr]})"] = (
            call(lambda: f.doStep(0.0, 0.01)), logs[-2:-1] if said == "ok" else logs[-1:])
    f, logs = fresh("bad-params")
    f.setupExperiment(startTime=0.0)
    f.setReal(pars, [-1e308] * len(pars))
    f.enterInitializationMode()
    # logged (status error) when initialising, every step refused
    init_status = call(f.exitInitializationMode)
    out["parameters out of range"] = (call(lambda: f.doStep(0.0, 0.01)), logs[:1], init_status)
    name, value = BAD[unit]
    f, logs = fresh("bad-param")
    f.setupExperiment(startTime=0.0)
    f.setReal([v.valueReference for v in md.modelVariables if v.name == name], [value])
    f.enterInitializationMode()
    init_status = call(f.exitInitializationMode)
    out["parameter out of range"] = (call(lambda: f.doStep(0.0, 0.01)), logs[:1], init_status)
    f, logs = fresh("state")
    init(f)
    if md.coSimulation.canGetAndSetFMUstate:
        t, h = 0.0, 0.01
        for _ in range(3):
            f.doStep(t, h)
            t += h
        s = f.getFMUstate()
        first = []
        for k in range(3):
            f.doStep(t + k * h, h)
            first.append(f.getReal(outs))
        f.setFMUstate(s)
        if ins:           # a failed step in between: restoring the state lets it go on
            good = f.getReal(ins)
            f.setReal(ins[:1], [math.nan])
            call(lambda: f.doStep(t, h))
            f.setFMUstate(s)
            f.setReal(ins, good)
        again = []
        for k in range(3):
            f.doStep(t + k * h, h)
            again.append(f.getReal(outs))
        f.freeFMUstate(s)
        out["state round trip"] = ("same" if first == again else "differs", logs[-1:])
    return out


def run_forked(fn, *args):
    """fn(*args) in a forked child; (exit status, its JSON result)."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        code = 0
        try:
            os.close(r)
            with os.fdopen(w, "w") as fh:
                json.dump(fn(*args), fh)
        except BaseException as exc:       # reported as a failure of the test, not a crash
            code = 3
            try:
                os.write(2, repr(exc).encode())
            except OSError:
                pass
        os._exit(code)
    os.close(w)
    with os.fdopen(r) as fh:
        data = fh.read()
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), (json.loads(data) if data else None)


@pytest.mark.parametrize("unit", UNITS)
def test_each_fmu_refuses_hostile_calls(fmu_dir, tmp_path, unit):
    from rowsim import fmu_build
    path = os.path.join(fmu_dir, fmu_build.fmu_file_name(unit))
    code, out = run_forked(abuse, path, str(tmp_path), unit)
    assert code == 0, f"the {unit} FMU crashed its process (exit {code})"
    for case, (outcome, said, *init_status) in out.items():
        if case == "state round trip":
            assert outcome == "same", (unit, case)
            continue
        assert outcome in ("discard", "error"), (unit, case, outcome)     # never fmi2Fatal
        assert said and said[0], (unit, case, "nothing logged")
        if case.startswith("parameter after"):
            assert "cannot change after initialisation" in said[0], (unit, case, said)
        if case.startswith("parameter"):
            assert init_status in ([], ["ok"]), (unit, case, init_status)
    name, value = BAD[unit]
    assert out["parameter out of range"][1] == [f"Rowsim{unit}: parameter {name} = {value!r}: must be "
                                                + out["parameter out of range"][1][0].split("must be ")[1]]
    assert "parameter " in out["parameters out of range"][1][0], out["parameters out of range"]
    expected = {"doStep before initialisation", "zero step", "negative step", "NaN step",
                "parameters out of range", "parameter out of range"}
    assert expected <= set(out), set(out)
    assert sum(c.startswith("parameter after initialisation") for c in out) == 2, set(out)


def test_master_names_unit_time_and_status(lw1x_ssp, read_ssp):
    """A step the units refuse (here: not initialised) is one line from the master."""
    from rowsim import ssp
    from rowsim.errors import StepFailed
    from rowsim.master import Execution
    system, folder = read_ssp(lw1x_ssp)
    ex = Execution(system, folder, "jacobi", origin=lw1x_ssp)
    try:
        with pytest.raises(StepFailed) as info:
            ex.step(0.01)
    finally:
        ex.free()
    msg = str(info.value)
    assert "\n" not in msg and "t = 0 s" in msg and "status discard" in msg, msg
    assert info.value.unit in UNITS and "not initialised" in msg, msg
