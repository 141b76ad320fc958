"""rowsim's modules import one another without cycles, and the components
(what an FMU carries) import nothing of the orchestrator.

Read from the import statements (every one, those inside functions too), so
an import deferred into a function to dodge a cycle is still a cycle here.
"""
import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the checkout


PACKAGES = {"rowsim": "orchestrator", "rowsim.components": "components",
            "rowsim.components.fmi": os.path.join("components", "fmi")}


def modules():
    """{module name: source path} of every rowsim module."""
    out = {}
    for pkg, folder in PACKAGES.items():
        for name in sorted(os.listdir(os.path.join(ROOT, folder))):
            if name.endswith(".py"):
                mod = pkg if name == "__init__.py" else f"{pkg}.{name[:-3]}"
                out[mod] = os.path.join(ROOT, folder, name)
    return out


def import_graph():
    """{module: set of rowsim modules its import statements name}."""
    mods = modules()
    graph = {}
    for mod, path in mods.items():
        pkg = mod if path.endswith("__init__.py") else mod.rsplit(".", 1)[0]
        with open(path) as fh:
            tree = ast.parse(fh.read(), path)
        names = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = pkg.split(".")[:len(pkg.split(".")) - node.level + 1]
                    base = ".".join(parts + ([node.module] if node.module else []))
                names.add(base)
                names.update(f"{base}.{a.name}" for a in node.names)
        graph[mod] = {n for n in names if n in mods and n != mod}
    return graph


def cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles():
    graph = import_graph()
    assert "rowsim.scenario" in graph["rowsim.hull_bem"]       # the graph sees imports at all
    assert cycles(graph) == []


def test_components_import_no_orchestrator_module():
    for mod, deps in import_graph().items():
        if mod.startswith("rowsim.components"):
            assert all(d.startswith("rowsim.components") for d in deps), (mod, deps)


def test_the_batched_engine_imports_no_integrator_and_no_spline():
    """A study's workers run the batched engine only: importing it must not pull
    in scipy.integrate (solve_ivp, now only the reference's DOP853) or
    scipy.interpolate (no longer used), 0.4-0.9 s of a study's start on 2 cores."""
    import subprocess
    import sys
    code = ("import sys, rowsim.batch, rowsim.study_evaluation; "
            "print(sorted(m for m in ('scipy.integrate', 'scipy.interpolate') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_a_reference_simulation_imports_no_scipy():
    """rowsim simulate's reference engine (RK45, orchestrator/adaptive.py, and
    the crew table's spline, components/splines.py) needs no scipy module:
    importing scipy.integrate or scipy.interpolate costs about 0.45 s of the
    1.5 s it is allowed (issue 16)."""
    import subprocess
    import sys
    code = ("import sys, rowsim; r = rowsim.simulate('studies/lw1x_race.toml'); "
            "assert r.metrics['steady_state'] == 'orbit'; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy')[:3])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert out.stdout.strip() == "[]", out.stdout
