"""The house: no import circle, one owner per piece of state, nothing set on import,
one behaviour for one mistake (issue 12)."""
import ast
import inspect
import json
import os
import pathlib
import subprocess
import sys
import types

import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.apps import paper
from skfem_contact.dynamics import step as step_module
from skfem_contact.lcp import solve_lcp
from skfem_contact.model.meshes import bar

PACKAGE = pathlib.Path(sc.__file__).parent

#: Circles known and accepted: none (io <-> simulate was broken by moving Result into
#: dynamics/result.py).
KNOWN_CIRCLES = set()

#: Top-level modules that only run or name what the rooms define.
FRONT_DOOR = {"__main__", "meshes"}

#: The rooms of the package, bottom first: each imports only from the rooms before it.
ROOMS = ["errors", "lcp", "model", "dynamics", "apps"]

#: What a user runs: nothing of the method imports these.
APPLICATIONS = {"skfem_contact.__main__"} | {
    ".".join(("skfem_contact",) + p.relative_to(PACKAGE).with_suffix("").parts)
    for p in (PACKAGE / "apps").glob("*.py") if p.stem != "__init__"} | {"skfem_contact.apps"}


# ------------------------------------------------------------ the import graph
def _modules():
    """``{dotted name: (path, package parts)}`` of every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
            package = parts
        else:
            package = parts[:-1]
        out[".".join(parts)] = (path, package)
    return out


def _imported(node, package, modules):
    """``(named, parents)``: the package's modules an ``import``/``from`` node names, and
    the packages whose ``__init__`` importing them runs first (lazy imports count too)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    elif node.level:
        base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
        # ``from . import x`` loads the submodule x when there is one, else the package
        names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
    else:
        names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules else node.module
                 for a in node.names]
    named = {n for n in names if n in modules}
    parents = {".".join(n.split(".")[:k]) for n in named for k in range(1, n.count(".") + 1)}
    return named, parents & set(modules)


def import_graph():
    """``{module: set of the package's modules it imports}``, from the source (AST)."""
    modules = _modules()
    graph = {}
    for name, (path, package) in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                named, parents = _imported(node, package, modules)
                # a module's own packages are already importing when it runs: only a
                # name taken from one of them (``from . import Scene``) is an edge
                deps |= named | {p for p in parents if not name.startswith(p + ".")}
        graph[name] = deps - {name}
    return graph


def find_cycle(graph):
    """One cycle of ``graph`` as a list ``[a, b, ..., a]``, or None (depth-first search)."""
    state, stack = {}, []

    def visit(v):
        state[v] = "open"
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if state.get(w) == "open":
                return stack[stack.index(w):] + [w]
            if w not in state:
                found = visit(w)
                if found:
                    return found
        state[v] = "done"
        stack.pop()
        return None

    for v in sorted(graph):
        if v not in state:
            found = visit(v)
            if found:
                return found
    return None


def _without_known(graph):
    return {a: {b for b in deps if frozenset({a, b}) not in KNOWN_CIRCLES} for a, deps in graph.items()}


def test_the_cycle_finder_finds_a_planted_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_graph_sees_lazy_and_relative_imports():
    graph = import_graph()
    # lazy, inside functions: bench imports step there
    assert "skfem_contact.dynamics.step" in graph["skfem_contact.apps.bench"]
    # ``from .lcp.core import x`` runs skfem_contact.lcp too
    assert {"skfem_contact.lcp", "skfem_contact.lcp.core"} <= graph["skfem_contact.dynamics.step"]
    assert "skfem_contact.errors" in graph["skfem_contact.lcp.core"]
    # names taken from the package itself: an edge to its __init__
    assert "skfem_contact" in graph["skfem_contact.apps.effects_bench"]
    assert "skfem_contact" not in graph["skfem_contact.model.bodies"]      # ``from . import forms``


def test_the_package_has_no_import_circle():
    cycle = find_cycle(_without_known(import_graph()))
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_the_lcp_package_imports_only_downward():
    graph = import_graph()
    for name in ("skfem_contact.lcp.core", "skfem_contact.lcp.lemke", "skfem_contact.lcp.qp",
                 "skfem_contact.lcp.dispatch"):
        outside = {d for d in graph[name] if not d.startswith("skfem_contact.lcp")}
        assert outside <= {"skfem_contact.errors"}, (name, outside)
    assert not graph["skfem_contact.lcp.core"] - {"skfem_contact.errors"}
    assert "skfem_contact.lcp.dispatch" not in graph["skfem_contact.lcp.qp"] | graph["skfem_contact.lcp.lemke"]


def test_the_method_never_imports_the_applications():
    graph = _without_known(import_graph())
    for name, deps in graph.items():
        if name not in APPLICATIONS:
            assert not deps & APPLICATIONS, (name, deps & APPLICATIONS)


def _room(name):
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None      # the package's front door: None


def test_the_rooms_are_the_package_layout():
    assert APPLICATIONS >= {"skfem_contact.apps.paper", "skfem_contact.apps.cli",
                            "skfem_contact.apps.io"}
    assert {_room(m) for m in _modules()} - {None} - FRONT_DOOR == set(ROOMS)


def test_each_room_imports_only_the_rooms_below_it():
    """errors < lcp < model < dynamics < apps; only apps may use the front door
    (``from .. import Contact``), which imports every room."""
    rank = {r: k for k, r in enumerate(ROOMS)}
    for name, deps in import_graph().items():
        room = _room(name)
        if room not in rank:
            continue                                 # skfem_contact itself, __main__
        for dep in deps:
            if dep == "skfem_contact":
                assert room == "apps", (name, dep)
            else:
                assert rank[_room(dep)] <= rank[room], (name, dep)


# --------------------------------------------------------- state and its owner
_MUTATORS = {"append", "extend", "update", "pop", "popitem", "setdefault", "clear", "add", "discard",
             "remove", "insert", "sort", "fill", "__setitem__"}


def _private(node):
    """True for ``X._name`` (not dunder) where X is not ``self`` or ``cls``."""
    return (isinstance(node, ast.Attribute) and node.attr.startswith("_")
            and not node.attr.startswith("__")
            and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")))


def _reaches(tree):
    """Each place a module changes another object's private attribute, or names one by string."""
    found = []
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, (ast.Assign, ast.Delete)):
            targets = node.targets
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        for t in targets:
            for sub in ast.walk(t):        # X._a = ..., X._a[k] = ..., (X._a, y) = ...
                if _private(sub):
                    found.append((node.lineno, ast.unparse(t)))
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute) and f.attr in _MUTATORS and _private(f.value):
                found.append((node.lineno, ast.unparse(node)))
            if (isinstance(f, ast.Name) and f.id in ("getattr", "setattr", "hasattr", "delattr")
                    and len(node.args) > 1 and isinstance(node.args[1], ast.Constant)
                    and isinstance(node.args[1].value, str) and node.args[1].value.startswith("_")
                    and not node.args[1].value.startswith("__")):
                # an attribute that may not exist yet, even on self: declare it instead
                found.append((node.lineno, ast.unparse(node)))
    return found


def test_the_state_checker_sees_a_planted_reach():
    tree = ast.parse("def f(self, ops):\n    ops._key = 1\n    ops._cache[k] = 2\n"
                     "    ops._cache.update(x)\n    getattr(self, '_last', None)\n    self._own = 3\n")
    assert [line for line, _ in _reaches(tree)] == [2, 3, 4, 5]


def test_no_module_changes_another_objects_private_state():
    found = {path.name: _reaches(ast.parse(path.read_text())) for path, _ in _modules().values()}
    assert not {k: v for k, v in found.items() if v}


def _flat():
    """A block resting on a plane under gravity: the force LCP's active set persists."""
    blk = sc.ElasticBody(bar(0.2, 0.1, 4, 2), sc.Material(E=1e4, nu=0.3, rho=1.0))
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    return sc.Scene([blk], [sc.Contact(blk, floor, surface_a="bottom")], gravity=(0.0, -9.81))


def _run(n, warm=True, monkeypatch=None):
    stepper, state, geom = sc.prepare(_flat(), dt=1e-3)
    if not warm:
        monkeypatch.setattr(step_module.Stepper, "_warm_start", lambda self, ops, q, report: None)
    out = []
    for state, report, geom in sc.evolve(stepper, state, geom):
        out.append((state, report))
        if state.step == n:
            return stepper, out, geom


def test_the_warm_start_still_hits_and_gives_the_backends_answer(monkeypatch):
    """The kept factor is reused while the active set holds: fewer factorisations than
    warm answers; and the motion equals a run in which the backend solves every step."""
    stepper, warm, geom = _run(60)
    assert stepper.operator_builds == 1
    ops = stepper.operators(geom.D, geom.DG)
    assert stepper.operator_builds == 1                # the operators every step used
    used = sum("warm" in r.solver.split("+") for _, r in warm)
    assert used >= 40
    assert 1 <= ops.warm_factorisations < used / 5
    _, cold, _ = _run(60, warm=False, monkeypatch=monkeypatch)
    assert not any("warm" in r.solver for _, r in cold)
    for (a, ra), (b, rb) in zip(warm, cold):
        scale = np.abs(b.V).max() + 1e-300
        assert np.abs(a.V - b.V).max() <= 1e-9 * scale
        assert np.abs(ra.P - rb.P).max() <= 1e-8 * (np.abs(rb.P).max() + 1e-300)


def test_new_operators_start_without_a_warm_guess():
    stepper, _, geom = _run(3)
    D, DG = geom.D, geom.DG
    fresh = step_module.Operators(stepper, D, DG)
    assert fresh.warm_guess() is None and fresh.warm_factorisations == 0
    A = np.zeros(D.shape[0], dtype=bool)
    fresh.remember_active(A)
    assert fresh.warm_guess() is None                  # an empty set: nothing to factor
    A[:2] = True
    fresh.remember_active(A)
    guess = fresh.warm_guess()
    assert np.array_equal(guess[0], A) and fresh.warm_factorisations == 1
    assert fresh.warm_guess()[1] is guess[1] and fresh.warm_factorisations == 1


def test_the_systems_caches_hit_and_stay_its_own():
    """Unchanged rows give the same objects again (the step's operators are recognised
    at once), also stacked over two contacts; a moved body gives new rows."""
    from skfem_contact.dynamics.system import System, linearize
    a = sc.ElasticBody(bar(0.2, 0.1, 4, 2), sc.Material(E=1e4, nu=0.3, rho=1.0))
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    wall = sc.RigidPlane(point=(0.2, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([a], [sc.Contact(a, floor, surface_a="bottom"),
                           sc.Contact(a, wall, surface_a="right")])
    system = System(scene)
    X, theta = np.array([a.com]), np.zeros(1)
    V = np.zeros(system.n_dofs)
    g1 = linearize(system, X, theta, V=V)
    g2 = linearize(system, X, theta, V=V)
    assert g1.D is g2.D and g1.DG is g2.DG
    assert g1.size == sum(c.check_vertices.size for c in scene.contacts) == 5 + 3
    g3 = linearize(system, X + [[0.0, 0.01]], theta, V=V)
    assert np.array_equal(g3.D.toarray(), g1.D.toarray())        # a translation keeps D ...
    np.testing.assert_allclose(g3.G0, g1.G0 + np.r_[-0.01 * np.ones(5), np.zeros(3)], atol=1e-15)
    g4 = linearize(system, X, np.array([0.01]), V=V)
    assert g4.D is not g1.D                                        # ... a rotation does not
    empty = linearize(system, X + [[-1.0, 1.0]], theta, reach=[1e-3, 1e-3], V=V)
    assert empty.size == 0 and linearize(system, X + [[-1.0, 1.0]], theta, reach=[1e-3, 1e-3]) is empty


# ---------------------------------------------------------------- global state
_IMPORT_ALL = """
import importlib, json, os, pkgutil, sys
env, cwd = dict(os.environ), os.getcwd()
import skfem_contact
names = sorted(m.name for m in pkgutil.walk_packages(skfem_contact.__path__, "skfem_contact."))
for name in names:
    importlib.import_module(name)
changed = {k: (env.get(k), v) for k, v in os.environ.items() if env.get(k) != v}
changed.update({k: (v, None) for k, v in env.items() if k not in os.environ})
print(json.dumps(dict(names=names, env=changed, cwd=[cwd, os.getcwd()])))
"""


def test_importing_every_module_changes_neither_the_environment_nor_the_folder(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE.parent)] + sys.path)
    out = subprocess.run([sys.executable, "-c", _IMPORT_ALL], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.splitlines()[-1])
    assert {"skfem_contact.apps.bench", "skfem_contact.apps.study", "skfem_contact.lcp.qp",
            "skfem_contact.__main__"} <= set(got["names"])
    assert got["env"] == {}
    assert got["cwd"][0] == got["cwd"][1]


def test_export_xdmf_leaves_the_working_folder_alone(tmp_path, monkeypatch):
    pytest.importorskip("meshio")
    pytest.importorskip("h5py")
    from skfem_contact.apps import io
    res = sc.simulate(paper.bar_scene(4), dt=2e-6, t_end=2e-5, fields_every=5)
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)

    def refuse(path):
        raise AssertionError(f"os.chdir({path!r}) called")

    monkeypatch.setattr(os, "chdir", refuse)
    path = io.export_xdmf(res, tmp_path / "bars.xdmf")
    assert (tmp_path / "bars.h5").is_file() and not list(elsewhere.iterdir())
    import meshio
    with meshio.xdmf.TimeSeriesReader(path) as reader:
        reader.read_points_cells()
        assert reader.num_steps == len(res.fields)


def test_the_paper_data_cannot_be_changed_by_a_caller():
    for data in (paper.BARS, paper.SPHERE, paper.TABLE1):
        with pytest.raises(TypeError):
            data["E"] = 1.0
    # a variant is a copy, and it is used
    soft = dict(paper.SPHERE, E=paper.SPHERE["E"] / 4)
    assert paper.hertz(0.1, soft)[0] < paper.hertz(0.1)[0] and paper.SPHERE["E"] == 1000.0


def test_no_paper_function_has_a_mutable_default():
    for name, f in inspect.getmembers(paper, inspect.isfunction):
        for p in inspect.signature(f).parameters.values():
            assert not isinstance(p.default, (dict, list, set, types.MappingProxyType)), (name, p.name)


def test_a_study_run_leaves_no_state_in_the_module():
    """The sphere's mesh was kept in a module dict that every run filled."""
    from skfem_contact.apps import study

    def sizes():
        return {k: len(v) for k, v in vars(study).items() if isinstance(v, (dict, list, set))}

    before = sizes()
    spec = study._spec("sphere", "test", "paper mesh", h="paper", dt=1e-3)
    make_scene, dt, t_end, _ = study._setup(spec)
    again = study._setup(spec)[0]
    assert make_scene().bodies[0].mesh is again().bodies[0].mesh     # still built once
    assert sizes() == before


# ------------------------------------------------ one behaviour for one mistake
def _lcp():
    return np.array([[2.0, 1.0], [1.0, 2.0]]), np.array([-1.0, 1.0])


def test_an_unknown_solver_is_the_same_error_everywhere():
    errors = []
    for call in (lambda: solve_lcp(*_lcp(), solver="nosuch"),
                 lambda: solve_lcp(*_lcp(), fallback="nosuch"),
                 lambda: sc.prepare(paper.bar_scene(4), dt=2e-6, solver="nosuch"),
                 lambda: sc.simulate(paper.bar_scene(4), dt=2e-6, t_end=2e-5, solver="nosuch")):
        with pytest.raises(sc.SolverNotFound, match="'nosuch' is not available") as err:
            call()
        errors.append(err.value)
    # both former behaviours stay caught
    assert all(isinstance(e, ValueError) and isinstance(e, sc.LCPError) for e in errors)
    assert "fallback" in str(errors[1]) and all("solver" in str(e) for e in errors[::2])


def test_one_default_solver():
    default = sc.lcp.DEFAULT_SOLVER
    for f in (sc.simulate, sc.prepare, solve_lcp, step_module.Stepper):
        assert inspect.signature(f).parameters["solver"].default == default, f
    assert solve_lcp(*_lcp()).solver == default
    stepper, _, _ = sc.prepare(paper.bar_scene(4), dt=2e-6)
    assert stepper.solver == default


@pytest.mark.parametrize("tol", [0.0, -1e-8, 1.0, 1.5, np.inf, np.nan, "1e-8", None, True])
def test_a_tol_outside_0_1_is_refused_everywhere(tol):
    M, q = _lcp()
    for call in (lambda: solve_lcp(M, q, tol=tol), lambda: sc.lcp.lemke(M, q, tol=tol),
                 lambda: sc.prepare(paper.bar_scene(4), dt=2e-6, tol=tol)):
        with pytest.raises(ValueError, match="tol"):
            call()


@pytest.mark.parametrize("tol", [1e-14, 1e-8, np.float32(1e-3), 0.5])
def test_a_tol_inside_0_1_is_accepted_everywhere(tol):
    M, q = _lcp()
    for solver in ("lemke", sc.lcp.DEFAULT_SOLVER):
        sol = solve_lcp(M, q, solver=solver, tol=tol)
        assert sol.residual <= tol
    stepper, _, _ = sc.prepare(paper.bar_scene(4), dt=2e-6, tol=tol)
    assert stepper.tol == tol


def test_the_front_door_meshes_names_the_model_meshes():
    """``skfem_contact.meshes`` (the first layout's path, which the peer comparison
    script imports) is the model's mesh module under another name, not a copy."""
    from skfem_contact import meshes
    from skfem_contact.model import meshes as model_meshes
    assert set(meshes.__all__) == set(model_meshes.__all__)
    assert all(getattr(meshes, n) is getattr(model_meshes, n) for n in model_meshes.__all__)
    graph = import_graph()
    assert graph["skfem_contact.meshes"] <= {"skfem_contact.model.meshes", "skfem_contact.model"}
