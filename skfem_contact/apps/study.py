"""The 'study' command: what accuracy costs in wall time (work-precision).

    OMP_NUM_THREADS=1 python -m skfem_contact study [--quick] [--out DIR]
                                                    [--scheduler ADDRESS] [--workers N]

Three cases with exact or classical references, each swept over the settings
a user can choose:

``bars``
    The paper's two steel bars (Huh & Kwak 1991, Fig. 4): exact force
    ``rho c A v0 / 2`` = 40.2 N for ``2 L1 / c`` = 31.2 us.
``sphere``
    The paper's axisymmetric sphere on a rigid plane at v0 = 0.1 (Table 1)
    against Hertz's quasi-static impact; a converged FE model sits about 2 %
    above Hertz (finite radius), so Hertz errors level off there.
``wall``
    A bar on a rigid wall, L = E = rho = A = 1, v0 = 1: exact force 1 on
    t in [0, 2], then the bar leaves at -1 with all its energy.
``friction``
    A block sliding to rest on a plane under gravity, Coulomb's mu = 0.3 and
    v0 = 1 m/s: it stops after ``v0^2 / (2 mu g)`` in time ``v0 / (mu g)``, and the
    friction work computed from the forces is the energy drop (elastic and
    ``RigidBody`` blocks, dt and mesh sweeps; dt is not a whole fraction of the
    stop time, so the stop falls inside a step).

Sweeps: mesh refinement at CFL 1, the CFL number at a fixed mesh, mesh
refinement at a fixed dt, the paper's time parameters (beta = 0.25,
gamma = 0.5, conditionally stable: the library refuses unstable runs, which
are recorded as such), lumped mass, velocity jumps off, and the LCP solver
(OSQP at several tolerances, every installed qpsolvers backend, Lemke).
Every sweep of the discretisation (mesh, dt/CFL, mass) is run with both
impact laws, ``impact="jumps"`` (the paper's velocity jumps) and
``impact="redistribution"`` (no mass at the contact nodes, see
:mod:`skfem_contact.dynamics.impact`); the figures draw one line per law (solid:
jumps, dashed: redistribution).

Every run is a plain dict (a *spec*) executed by the top-level
:func:`run_spec`, so a local process pool (default) and a Dask cluster
(``--scheduler``) run the same code. Only ``simulate`` is timed (scene and
mesh building are not); runs faster than 0.3 s are repeated up to three
times and the fastest is kept. Workers pin ``OMP_NUM_THREADS=1`` before they
import numpy (spawned processes); start the parent, and any Dask worker, with
``OMP_NUM_THREADS=1`` as well.

Outputs in DIR (default ``study_out``): ``study.csv``, ``study.md`` and the
work-precision figures ``wp_bars.png``, ``wp_sphere.png``, ``wp_wall.png``,
``wp_friction.png``.
"""
import functools
import os

CASES = ("bars", "sphere", "wall", "friction")
OSQP_EPS = (1e-4, 1e-6, 1e-10)
QP_BACKENDS = ("daqp", "quadprog", "piqp", "clarabel")

#: The CSV columns, in order.
COLUMNS = ["id", "case", "family", "point", "n", "h", "elements", "dofs", "dt", "cfl", "steps",
           "beta", "gamma", "mass", "jumps", "impact", "solver", "eps", "status",
           "force_rms", "plateau_rms", "peak_error", "duration_error", "energy_drift",
           "max_penetration", "stop_distance_error", "stop_time_error", "dissipation_error",
           "lcp_solves", "impulses", "fallbacks", "max_residual",
           "wall_time", "cpu_time", "repeats", "worker"]

#: What each error column means (for the table legend and the plots).
METRICS = {
    "force_rms": "force RMS error over the exact contact window, relative to the exact force "
                 "(bars, wall: vs the exact force averaged over each step; sphere: vs Hertz's "
                 "history, relative to Hertz's peak)",
    "plateau_rms": "force RMS error on the plateau (20-80 % of the exact duration after the "
                   "first contact), relative (the paper's measure; bars and wall)",
    "peak_error": "peak force / reference peak - 1 (sphere: T/40 moving average vs Hertz)",
    "duration_error": "contact duration / exact duration - 1 (bars, wall: half-force "
                      "crossing; sphere: force above 1e-3 of its peak)",
    "energy_drift": "total energy final / initial - 1",
    "max_penetration": "largest gap G > 0 over all steps and check points, m",
    "stop_distance_error": "friction: sliding distance / (v0^2 / (2 mu g)) - 1",
    "stop_time_error": "friction: first step end at rest (|v| <= 1e-6 v0) / (v0 / (mu g)) - 1",
    "dissipation_error": "friction: friction work from the forces / energy drop - 1",
}

WALL = dict(L=1.0, height=0.05, v0=1.0, t_end=3.0, force=1.0, duration=2.0)
SPHERE_V0 = 0.1
SPHERE_DT = 0.5e-3
#: The sliding block: 0.1 m x 0.05 m steel-like (plane strain), mu, v0 (m/s), g (m/s^2).
FRICTION = dict(mu=0.3, v0=1.0, g=9.81, width=0.1, height=0.05, E=2e9, nu=0.3, rho=7850.0)


# ------------------------------------------------------------------ workers
def _init_worker():
    """Pin BLAS/OpenMP to one thread: set before numpy is imported in a fresh worker.

    Spawned pool workers inherit ``OMP_NUM_THREADS=1`` from the parent, which
    sets it before starting them; this initializer sets it again (for any
    child they start) and, where threadpoolctl is installed, also limits a
    BLAS that was already loaded (a Dask worker started without the variable).
    """
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


def _worker_name():
    import socket
    return f"{socket.gethostname()}:{os.getpid()}"


# -------------------------------------------------------------------- specs
def _spec(case, family, point, **kw):
    s = dict(case=case, family=family, point=point, n=None, h=None, cfl=None, dt=None,
             beta=0.5, gamma=0.5, mass="consistent", jumps=True, impact="jumps", solver="daqp",
             eps=None)
    s.update(kw)
    # plain Python scalars only (numpy floats would tie the specs to numpy when unpickled)
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in s.items()}


def _solvers():
    from ..lcp import available_solvers
    have = available_solvers()
    return [b for b in QP_BACKENDS if b in have] + ["lemke"]


def _solver_specs(case, family, **kw):
    """OSQP at each tolerance, every installed backend that suits, and Lemke."""
    out = [_spec(case, family, f"osqp eps={e:g}", solver="osqp", eps=e, **kw) for e in OSQP_EPS]
    return out + [_spec(case, family, s, solver=s, **kw) for s in _solvers()]


def build_specs(quick=False, cases=CASES):
    """The list of run specs (plain dicts) of the quick or the full study."""
    from . import paper
    specs = []
    if "bars" in cases:
        B = "bars"
        refine = (4, 8, 16, 32, 64) if quick else (4, 8, 16, 32, 64, 128, 256)
        specs += [_spec(B, "CFL 1, refine", f"n1={n}", n=n, cfl=1.0) for n in refine]
        n0 = 8 if quick else 16
        fixed = (8, 16, 32, 64) if quick else (16, 32, 64, 128, 256)
        specs += [_spec(B, f"fixed dt (CFL 1 at n1={n0}), refine", f"n1={n}", n=n,
                        dt=paper.cfl_dt(n0)) for n in fixed]
        cfls = (0.5, 1.0, 2.0, 4.0) if quick else (0.25, 0.5, 1.0, 2.0, 4.0)
        specs += [_spec(B, "n1=32, CFL sweep", f"CFL {c:g}", n=32, cfl=c) for c in cfls]
        few = (8, 32) if quick else (4, 16, 64, 256)
        specs += [_spec(B, "paper beta=0.25, CFL 1", f"n1={n}", n=n, cfl=1.0, beta=0.25) for n in few]
        specs += [_spec(B, "paper beta=0.25, CFL 1", "n1=32 CFL 2", n=32, cfl=2.0, beta=0.25),
                  _spec(B, "paper setting", "n1=4 dt=2us", n=4, dt=2e-6, beta=0.25)]
        specs += [_spec(B, "lumped mass, CFL 1", f"n1={n}", n=n, cfl=1.0, mass="lumped") for n in few]
        specs += [_spec(B, "jumps off, CFL 1", f"n1={n}", n=n, cfl=1.0, jumps=False) for n in few]
        nsol = 16 if quick else 64
        specs += _solver_specs(B, f"LCP solver, n1={nsol} CFL 1", n=nsol, cfl=1.0)
    if "wall" in cases:
        W = "wall"
        refine = (16, 32, 64, 128) if quick else (16, 32, 64, 128, 256, 512)
        specs += [_spec(W, "CFL 1, refine", f"n={n}", n=n, cfl=1.0) for n in refine]
        n0 = 16 if quick else 32
        fixed = (16, 64) if quick else (32, 64, 128, 256, 512)
        specs += [_spec(W, f"fixed dt (CFL 1 at n={n0}), refine", f"n={n}", n=n, dt=1.0 / n0)
                  for n in fixed]
        cfls = (0.5, 1.0, 2.0) if quick else (0.25, 0.5, 1.0, 2.0, 4.0)
        specs += [_spec(W, "n=64, CFL sweep", f"CFL {c:g}", n=64, cfl=c) for c in cfls]
        few = (16, 64) if quick else (16, 64, 256)
        specs += [_spec(W, "paper beta=0.25, CFL 1", f"n={n}", n=n, cfl=1.0, beta=0.25) for n in few]
        specs += [_spec(W, "paper beta=0.25, CFL 1", "n=64 CFL 2", n=64, cfl=2.0, beta=0.25)]
        specs += [_spec(W, "lumped mass, CFL 1", f"n={n}", n=n, cfl=1.0, mass="lumped") for n in few]
        if not quick:
            specs += [_spec(W, "lumped, paper beta=0.25, CFL 2", f"n={n}", n=n, cfl=2.0,
                            beta=0.25, mass="lumped") for n in (64, 256)]
        specs += [_spec(W, "jumps off, CFL 1", f"n={n}", n=n, cfl=1.0, jumps=False) for n in few]
        if not quick:
            specs += _solver_specs(W, "LCP solver, n=64 CFL 1", n=64, cfl=1.0)
    if "sphere" in cases:
        S = "sphere"
        if quick:
            specs += [_spec(S, "mesh refine, dt=1ms", "paper mesh" if h == "paper" else f"h={h:g}",
                            h=h, dt=1e-3) for h in ("paper", 0.12, 0.06)]
            specs += [_spec(S, "paper beta=0.25, paper mesh", "dt=0.5ms", h="paper", dt=0.5e-3, beta=0.25),
                      _spec(S, "paper beta=0.25, h=0.12", "dt=1ms", h=0.12, dt=1e-3, beta=0.25),
                      _spec(S, "jumps off, dt=1ms", "h=0.12", h=0.12, dt=1e-3, jumps=False),
                      _spec(S, "LCP solver, h=0.12 dt=1ms", "lemke", h=0.12, dt=1e-3, solver="lemke")]
        else:
            dt = SPHERE_DT
            specs += [_spec(S, "mesh refine, dt=0.5ms", "paper mesh" if h == "paper" else f"h={h:g}",
                            h=h, dt=dt) for h in ("paper", 0.12, 0.06, 0.03, 0.015)]
            specs += [_spec(S, "h=0.06, dt sweep", f"dt={d * 1e3:g}ms", h=0.06, dt=d)
                      for d in (2e-3, 1e-3, 0.5e-3, 0.25e-3)]
            specs += [_spec(S, "paper beta=0.25, paper mesh", "dt=0.5ms", h="paper", dt=dt, beta=0.25),
                      _spec(S, "paper beta=0.25, h=0.06", "dt=0.5ms", h=0.06, dt=dt, beta=0.25),
                      _spec(S, "paper beta=0.25, h=0.06", "dt=0.075ms", h=0.06, dt=0.075e-3, beta=0.25)]
            specs += [_spec(S, "lumped mass, dt=0.5ms", f"h={h:g}", h=h, dt=dt, mass="lumped")
                      for h in (0.12, 0.06, 0.03)]
            specs += [_spec(S, "jumps off, dt=0.5ms", f"h={h:g}", h=h, dt=dt, jumps=False)
                      for h in (0.12, 0.06, 0.03)]
            specs += _solver_specs(S, "LCP solver, h=0.06 dt=0.5ms", h=0.06, dt=dt)
    if "friction" in cases:
        F = "friction"
        # steps per stop time: not whole numbers, the stop falls inside a step
        per = (12.5, 25.5, 50.5) if quick else (12.5, 25.5, 50.5, 100.5, 200.5)
        specs += [_spec(F, "elastic 4x2, dt sweep", f"T/{k:g}", n=4, per=k, body="elastic") for k in per]
        specs += [_spec(F, "rigid block, dt sweep", f"T/{k:g}", n=4, per=k, body="rigid") for k in per]
        meshes_ = (2, 4) if quick else (2, 4, 8)
        specs += [_spec(F, "T/50.5, mesh refine", f"{n}x{n // 2}", n=n, per=50.5, body="elastic")
                  for n in meshes_]
    specs += [dict(s, impact="redistribution") for s in specs if _both_laws(s)]
    for k, s in enumerate(specs):
        s["id"] = k
    return specs


def _both_laws(spec):
    """Sweeps of the discretisation run with both impact laws; redistribution needs the
    unconditionally stable pair, has no jumps to switch off, and the solver sweeps
    compare solvers, not laws."""
    return (spec["beta"] == 0.5 and spec["jumps"] and spec["solver"] == "daqp"
            and spec["case"] != "friction"          # the block never loses contact
            and not spec["family"].startswith(("LCP solver", "paper")))


def _cost(spec):
    """A rough run-time estimate, to start the long runs first."""
    if spec["case"] == "sphere":
        h = 0.4 if spec["h"] == "paper" else spec["h"]
        return 200.0 * (0.06 / h) ** 1.2 * SPHERE_DT / spec["dt"]
    if spec["case"] == "friction":
        return 0.02 * spec["per"] * spec["n"] ** 2
    steps = 1.0 / (spec["cfl"] or 1.0) if spec["dt"] is None else 1.0 / (spec["n"] * spec["dt"])
    return spec["n"] ** 2 * steps * 1e-3


# -------------------------------------------------------------- one run
@functools.lru_cache(maxsize=8)
def _sphere_mesh(h):
    """The sphere's half-disk: the paper's mesh (``h="paper"``) or graded to ``h_contact=h``.

    Memoised rather than kept by the study run: the result is a pure function of
    a hashable ``h`` (the mesher's random draws are seeded), and the specs run one
    at a time in pool or Dask workers, each with its own cache, so a mesh is built
    once per worker (up to 0.7 s) and no cache object has to travel with every spec.
    """
    from ..model import meshes
    from . import paper
    R = paper.SPHERE["R"]
    return meshes.half_disk_paper(R) if h == "paper" else meshes.half_disk(R, h_contact=h)


def _setup(spec):
    """``(scene factory, dt, t_end, cfl)`` of a spec."""
    from . import paper
    case, n = spec["case"], spec["n"]
    if case == "bars":
        p = paper.BARS
        dt = spec["dt"] if spec["dt"] is not None else paper.cfl_dt(n, spec["cfl"])
        cfl = dt * (p["E"] / p["rho"]) ** 0.5 * n / p["L1"]
        return (lambda: paper.bar_scene(n, spec["mass"])), dt, p["t_end"], cfl
    if case == "wall":
        dt = spec["dt"] if spec["dt"] is not None else spec["cfl"] / n
        return (lambda: _wall_scene(n, spec["mass"])), dt, WALL["t_end"], dt * n / WALL["L"]
    if case == "sphere":
        mesh = _sphere_mesh(spec["h"])
        T = paper.hertz(SPHERE_V0)[1]
        return (lambda: paper.sphere_scene(mesh, SPHERE_V0, mass=spec["mass"])), spec["dt"], \
            1.3 * T, float("nan")
    if case == "friction":
        import numpy as np
        f = FRICTION
        T = f["v0"] / (f["mu"] * f["g"])
        dt = T / spec["per"]                         # per: steps per stop time
        steps = int(np.ceil(1.25 * spec["per"]))     # a whole number of steps past the stop
        return (lambda: _friction_scene(n, spec.get("body", "elastic"))), dt, steps * dt, float("nan")
    raise ValueError(f"unknown case {case!r}")


def _friction_scene(n, body="elastic"):
    """The block of ``FRICTION`` (``n`` x ``n/2`` quads) sliding at v0 on the plane y = 0."""
    import numpy as np
    from skfem import MeshQuad

    import skfem_contact as sc
    f = FRICTION
    mesh = MeshQuad.init_tensor(np.linspace(0.0, f["width"], n + 1),
                                np.linspace(0.0, f["height"], max(n // 2, 1) + 1)).with_boundaries(
        {"bottom": lambda x: np.isclose(x[1], 0.0)})
    if body == "rigid":
        blk = sc.RigidBody(mesh, density=f["rho"], model="plane_strain", velocity=(f["v0"], 0.0),
                           name="block")
    else:
        blk = sc.ElasticBody(mesh, sc.Material(E=f["E"], nu=f["nu"], rho=f["rho"]),
                             model="plane_strain", velocity=(f["v0"], 0.0), name="block")
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    return sc.Scene([blk], [sc.Contact(blk, floor, surface_a="bottom", friction=f["mu"])],
                    gravity=(0.0, -f["g"]))


def friction_metrics(res):
    """Stop distance, stop time and friction-dissipation errors of a sliding-to-rest run."""
    import numpy as np
    f = FRICTION
    vx, x = res.com_velocity[:, 0, 0], res.com_position[:, 0, 0]
    rest = vx <= 1e-6 * f["v0"]
    stop = float(res.t[np.argmax(rest)]) if rest.any() else float("nan")
    E = res.energy
    drop = E["total"][0] - E["total"][-1]
    dist = f["v0"] ** 2 / (2 * f["mu"] * f["g"])
    return dict(stop_distance_error=float((x[-1] - x[0]) / dist - 1.0),
                stop_time_error=stop / (f["v0"] / (f["mu"] * f["g"])) - 1.0,
                dissipation_error=float(E["friction"][-1] / drop - 1.0))


def _wall_scene(n, mass="consistent"):
    """The bar on a rigid wall: L = E = rho = A = 1 (height 0.05, thickness 20), v0 = 1."""
    import skfem_contact as sc
    from ..model.meshes import bar
    H = WALL["height"]
    body = sc.ElasticBody(bar(WALL["L"], H, n), sc.Material(E=1.0, nu=0.0, rho=1.0),
                          model="plane_stress", thickness=1.0 / H, velocity=(WALL["v0"], 0.0),
                          mass=mass, name="bar")
    wall = sc.RigidPlane(point=(WALL["L"], 0.0), normal=(-1.0, 0.0))
    return sc.Scene([body], contacts=[sc.Contact(body, wall, surface_a="right")])


def _step_window_rms(res, F_ref, T_ref):
    """RMS of ``F - F_ref`` over the steps overlapping ``[0, T_ref]``, relative to ``F_ref``.

    The reference of a step is the exact force averaged over it, so the steps
    that straddle the contact's start and end are judged fairly.
    """
    import numpy as np
    t, F = res.t, res.contact_force[:, 0]
    lo, hi = t[:-1], t[1:]
    share = np.clip(np.minimum(hi, T_ref) - np.maximum(lo, 0.0), 0.0, None) / (hi - lo)
    w = share > 0
    return float(np.sqrt(np.mean((F[1:][w] - F_ref * share[w]) ** 2)) / F_ref)


def _plateau_rms(res, F_ref, T_ref):
    import numpy as np
    from .paper import first_episode
    start, _ = first_episode(res)
    t, F = res.force_time, res.contact_force[:, 0]
    w = (t >= start + 0.2 * T_ref) & (t <= start + 0.8 * T_ref)
    return float(np.sqrt(np.mean((F[w] - F_ref) ** 2)) / F_ref) if w.any() else float("nan")


def _metrics(spec, res):
    import numpy as np
    from . import paper
    E = res.energy["total"]
    out = dict(energy_drift=float(E[-1] / E[0] - 1.0), max_penetration=float(res.penetration.max()))
    if spec["case"] == "friction":
        out.update(friction_metrics(res), force_rms=float("nan"), plateau_rms=float("nan"),
                   peak_error=float("nan"), duration_error=float("nan"))
        return out
    if spec["case"] == "sphere":
        F_h, T_h, _ = paper.hertz(SPHERE_V0)
        m = paper.sphere_metrics(res, SPHERE_V0)
        tf, F = res.force_time, res.contact_force[:, 0]
        w = (tf >= 0.0) & (tf <= T_h)
        ref = paper.hertz_history(SPHERE_V0, tf[w])
        out.update(force_rms=float(np.sqrt(np.mean((F[w] - ref) ** 2)) / F_h),
                   plateau_rms=float("nan"), peak_error=m["max_force"] / F_h - 1.0,
                   duration_error=(m["duration"] / T_h - 1.0) if m["complete"] else float("nan"))
        return out
    if spec["case"] == "bars":
        F_ref, T_ref = paper.bar_reference()
    else:
        F_ref, T_ref = WALL["force"], WALL["duration"]
    start, end = paper.first_episode(res)
    out.update(force_rms=_step_window_rms(res, F_ref, T_ref),
               plateau_rms=_plateau_rms(res, F_ref, T_ref),
               peak_error=float(res.contact_force[:, 0].max() / F_ref - 1.0),
               duration_error=float((end - start) / T_ref - 1.0))
    return out


def run_spec(spec, min_time=0.3, max_repeats=3):
    """Run one spec and return its CSV row (a dict): errors, LCP counts, wall time.

    A top-level function of plain-dict arguments, so process pools and Dask
    can ship it. Failures (an unstable parameter pair refused, an LCP or
    closed-set failure) are recorded in ``status`` rather than raised.
    """
    _init_worker()
    import time

    import numpy as np

    from ..errors import SkfemContactError
    from ..dynamics.simulate import simulate

    row = {c: spec.get(c) for c in COLUMNS}
    row.update(worker=_worker_name(), status="ok", repeats=0)
    for c in ("force_rms", "plateau_rms", "peak_error", "duration_error", "energy_drift",
              "max_penetration", "max_residual", "wall_time", "cpu_time", "stop_distance_error",
              "stop_time_error", "dissipation_error"):
        row[c] = float("nan")
    kwargs = dict(beta=spec["beta"], gamma=spec["gamma"], solver=spec["solver"],
                  jumps=spec["jumps"], impact=spec.get("impact", "jumps"))
    if spec.get("eps") is not None:
        kwargs["solver_options"] = {"eps_abs": spec["eps"], "eps_rel": spec["eps"]}
    try:
        make_scene, dt, t_end, cfl = _setup(spec)
        row.update(dt=dt, cfl=cfl)
        best, cpu, res = np.inf, np.inf, None
        while row["repeats"] < max_repeats:
            scene = make_scene()          # fresh: assembly is part of what simulate costs
            start, start_cpu = time.perf_counter(), time.process_time()
            res = simulate(scene, dt=dt, t_end=t_end, **kwargs)
            best = min(best, time.perf_counter() - start)
            cpu = min(cpu, time.process_time() - start_cpu)
            row["repeats"] += 1
            if best * row["repeats"] >= min_time:
                break
    except (SkfemContactError, ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
        kind = type(err).__name__
        row["status"] = ("refused" if kind == "StabilityError" else "failed") + f": {kind}: {err}"
        part = getattr(err, "result", None)
        if part is not None:
            row["steps"] = part.stats["steps"]
        return row
    b = scene.bodies
    row.update(elements=int(sum(x.mesh.t.shape[1] for x in b)),
               dofs=int(sum(x.free_dofs.size for x in b)),
               steps=res.stats["steps"], lcp_solves=res.stats["lcp_solves"],
               impulses=res.stats["impulses"], fallbacks=res.stats["fallbacks"],
               max_residual=float(res.residual.max()), wall_time=float(best), cpu_time=float(cpu))
    row.update(_metrics(spec, res))
    return row


# ------------------------------------------------------------ executors
def dask_client(address):
    """A ``dask.distributed.Client`` for ``address``; the import happens only here."""
    try:
        from dask.distributed import Client
    except ImportError as err:
        raise ImportError("--scheduler needs dask.distributed, which is not installed: "
                          "pip install skfem-contact[distributed]") from err
    return Client(address)


def run_study(specs, workers=None, scheduler=None, client=None, progress=print):
    """Run ``specs`` and return their rows in spec order.

    By default a local ``ProcessPoolExecutor`` of ``workers`` (default
    ``min(2, cpu count)``) spawned processes; ``workers=0`` runs in this
    process. With ``scheduler`` (an address) or ``client`` (a
    ``dask.distributed.Client``) the runs go to that Dask cluster instead.
    """
    order = sorted(range(len(specs)), key=lambda k: -_cost(specs[k]))
    rows = [None] * len(specs)

    def done(k, row, count):
        rows[k] = row
        if progress:
            progress(f"[{count}/{len(specs)}] {row['case']:6s} {row['family']} | {row['point']}: "
                     f"{row['status'].split(':')[0]}, {row['wall_time']:.3g} s")

    own = False
    if scheduler is not None and client is None:
        client, own = dask_client(scheduler), True
    if client is not None:
        from dask.distributed import as_completed
        try:
            client.run(_init_worker)
            futures = {client.submit(run_spec, specs[k], pure=False, key=f"skfem-study-{k}-{os.getpid()}"): k
                       for k in order}
            for count, fut in enumerate(as_completed(futures), 1):
                done(futures[fut], fut.result(), count)
        finally:
            if own:
                client.close()
        return rows
    if workers == 0:
        _init_worker()
        for count, k in enumerate(order, 1):
            done(k, run_spec(specs[k]), count)
        return rows
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    workers = workers or min(2, os.cpu_count() or 1)
    # spawned (not forked) workers import numpy afresh, with the variable already set
    before = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                 mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(run_spec, specs[k]): k for k in order}
            for count, fut in enumerate(as_completed(futures), 1):
                done(futures[fut], fut.result(), count)
    finally:
        if before is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = before
    return rows


# --------------------------------------------------------------- outputs
def _fmt(x, spec=".3g"):
    if x is None:
        return ""
    if isinstance(x, float):
        return "" if x != x else format(x, spec)
    return str(x)


_TABLE = [("family", "family", str), ("impact", "impact", str), ("point", "point", str),
          ("dofs", "DOFs", str),
          ("dt", "dt", _fmt), ("cfl", "CFL", lambda x: _fmt(x, ".2f")), ("steps", "steps", str),
          ("status", "status", lambda s: s if s == "ok" else s.split(":")[0]),
          ("force_rms", "force RMS", _fmt), ("plateau_rms", "plateau RMS", _fmt),
          ("peak_error", "peak err", lambda x: _fmt(x, "+.3g")),
          ("duration_error", "duration err", lambda x: _fmt(x, "+.3g")),
          ("energy_drift", "energy drift", lambda x: _fmt(x, "+.2e")),
          ("max_penetration", "max pen. m", lambda x: _fmt(x, ".1e")),
          ("lcp_solves", "steps w/ LCP", str), ("fallbacks", "fallbacks", str),
          ("max_residual", "max residual", lambda x: _fmt(x, ".1e")),
          ("wall_time", "wall s", lambda x: _fmt(x, ".3f")),
          ("cpu_time", "CPU s", lambda x: _fmt(x, ".3f"))]


_FORCE_ERRORS = ("force_rms", "plateau_rms", "peak_error", "duration_error", "energy_drift")
_FRICTION_TABLE = [("stop_distance_error", "stop distance err", lambda x: _fmt(x, "+.3g")),
                   ("stop_time_error", "stop time err", lambda x: _fmt(x, "+.3g")),
                   ("dissipation_error", "dissipation err", lambda x: _fmt(x, "+.2e"))]


def markdown_table(rows, case=None):
    """The rows (of one case) as a markdown table."""
    sel = [r for r in rows if case is None or r["case"] == case]
    cols = _TABLE if case is not None else [("case", "case", str)] + _TABLE
    if case == "sphere":
        cols = [c for c in cols if c[0] not in ("cfl", "plateau_rms")]
    if case == "friction":      # no force history to judge: the stop and the dissipation
        at = [c[0] for c in cols].index("force_rms")
        cols = [c for c in cols[:at] if c[0] != "cfl"] + _FRICTION_TABLE + \
            [c for c in cols[at:] if c[0] not in _FORCE_ERRORS]
    head = "| " + " | ".join(c[1] for c in cols) + " |"
    rule = "|" + "|".join("---" for _ in cols) + "|"
    body = ["| " + " | ".join(fmt(r[key]) if r[key] is not None else "" for key, _, fmt in cols) + " |"
            for r in sel]
    return "\n".join([head, rule] + body)


_TITLES = {"bars": "Two bars in longitudinal impact (exact: 40.2 N for 31.2 us)",
           "sphere": "Sphere on a rigid plane, v0 = 0.1, against Hertz",
           "wall": "Bar on a rigid wall (exact: force 1 on [0, 2], energy kept)",
           "friction": "A block sliding to rest, mu = 0.3, v0 = 1 m/s (exact: v0^2/(2 mu g), v0/(mu g))"}


def write_outputs(rows, out, meta, clock="wall"):
    """Write ``study.csv``, ``study.md`` and the figures to ``out``; return their paths."""
    import csv
    os.makedirs(out, exist_ok=True)
    paths = [os.path.join(out, "study.csv"), os.path.join(out, "study.md")]
    with open(paths[0], "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in COLUMNS})
    lines = [f"# Work-precision study{' (quick)' if meta.get('quick') else ''}", "",
             f"Command: `{meta['command']}`  ", f"Runs: {len(rows)}, total {meta['runtime']:.1f} s "
             f"on {meta['workers']} ({meta['machine']}).", "",
             "Wall time is the `simulate` call only (assembly, factorisation and all steps; "
             "not mesh or scene building), the fastest of up to three repeats for runs under 0.3 s; "
             "CPU time is the worker's process time over the same call (less sensitive to other "
             "load on the machine).",
             "", "Columns:", ""]
    lines += [f"- **{k}**: {v}" for k, v in METRICS.items()]
    lines += ["- **steps w/ LCP**: steps that solved a complementarity problem; **fallbacks**: "
              "steps where the chosen QP backend missed the residual 1e-8 and Lemke answered; "
              "**max residual**: largest relative complementarity residual (after our exact "
              "active-set polish).", ""]
    for case in CASES:
        if any(r["case"] == case for r in rows):
            lines += [f"## {_TITLES[case]}", "", f"![{case}](wp_{case}.png)", "",
                      markdown_table(rows, case), ""]
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        lines += ["## Runs that did not finish", ""]
        lines += [f"- {r['case']} / {r['family']} / {r['point']}: {r['status']}" for r in bad]
        lines.append("")
    with open(paths[1], "w") as fh:
        fh.write("\n".join(lines))
    for case in CASES:
        if any(r["case"] == case and r["status"] == "ok" for r in rows):
            paths.append(plot_case(rows, case, os.path.join(out, f"wp_{case}.png"), clock))
    return paths


_PANELS = {
    "bars": [("plateau_rms", "force RMS error on the plateau (relative)"),
             ("force_rms", "force RMS error, whole contact window (relative)"),
             ("duration_error", "|contact duration error| (relative)")],
    "wall": [("plateau_rms", "force RMS error on the plateau (relative)"),
             ("force_rms", "force RMS error, whole contact window (relative)"),
             ("energy_drift", "|energy drift| = |E_end/E_0 - 1|")],
    "friction": [("stop_distance_error", "|stop distance error| (relative)"),
                 ("stop_time_error", "|stop time error| (relative)"),
                 ("dissipation_error", "|friction work / energy drop - 1|")],
    "sphere": [("peak_error", "|peak force error| vs Hertz (relative)"),
               ("duration_error", "|contact duration error| vs Hertz (relative)"),
               ("force_rms", "force RMS vs Hertz history (rel. to Hertz peak)")],
}


def plot_case(rows, case, path, clock="wall"):
    """Work-precision figure of one case: three error panels and the LCP solver costs.

    Each error panel plots |error| against the wall (or CPU) time of ``simulate``,
    log-log, one line per sweep family (points labelled with the swept value);
    the fourth panel compares the solvers of the solver family, whose errors
    coincide, by wall time.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    sel = [r for r in rows if r["case"] == case and r["status"] == "ok"]
    families = list(dict.fromkeys(r["family"] for r in sel))
    laws = [(j, fam, law) for j, fam in enumerate(families) for law in ("jumps", "redistribution")
            if any(r["family"] == fam and r.get("impact", "jumps") == law for r in sel)]
    markers = "osD^v<>ph*X"
    cmap = plt.get_cmap("tab10")
    fig, axes = plt.subplots(2, 2, figsize=(13.5, 10.5))
    for ax, (key, label) in zip(axes.flat, _PANELS[case]):
        for j, fam, law in laws:
            pts = [r for r in sel if r["family"] == fam and r.get("impact", "jumps") == law]
            redist = law == "redistribution"
            x = np.array([r[f"{clock}_time"] for r in pts])
            y = np.abs(np.array([r[key] for r in pts], dtype=float))
            ok = np.isfinite(y) & (y > 0)
            if not ok.any():
                continue
            solver = fam.startswith("LCP solver")
            color = cmap(j % 10)
            ax.plot(x[ok], y[ok], ls="none" if solver else "--" if redist else "-",
                    marker=markers[j % len(markers)], color=color, ms=8 if solver else 5, lw=1.3,
                    label=fam + (", redistribution" if redist else ""),
                    mfc="none" if solver or redist else color)
            if solver:
                continue    # their errors coincide; the fourth panel names them
            placed = []    # label the ends, and the points in between that have room
            idx = np.nonzero(ok)[0]
            for k in [idx[0], idx[-1]] + list(idx[1:-1]):
                p = (np.log10(x[k]), np.log10(y[k]))
                if all(abs(p[0] - q[0]) > 0.12 or abs(p[1] - q[1]) > 0.08 for q in placed):
                    placed.append(p)
                    ax.annotate(pts[k]["point"], (x[k], y[k]), textcoords="offset points",
                                xytext=(4, -9 if redist else 3), fontsize=7, color=color)
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            # 1-2-5 labels over short ranges, decades over long ones; no minor labels
            wide = np.log10(lim[1] / lim[0]) > 3.0
            axis.set_major_locator(LogLocator(base=10.0, subs=(1.0,) if wide else (1.0, 2.0, 5.0)))
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(f"{'wall' if clock == 'wall' else 'CPU'} time of simulate, s")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.25)
    _solver_panel(axes.flat[3], sel, case)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle(f"Work-precision: {_TITLES[case]}\n(errors in absolute value; lower left is "
                 f"better; solid: velocity jumps, dashed: mass redistribution)", fontsize=12)
    nrow = -(-len(labels) // 3)
    fig.tight_layout(rect=(0, 0.025 * nrow + 0.01, 1, 0.97))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _solver_panel(ax, sel, case):
    """Horizontal bars: wall and CPU time of each solver of the solver family."""
    import numpy as np
    pts = [r for r in sel if r["family"].startswith("LCP solver") and r.get("impact", "jumps") == "jumps"]
    if not pts:
        ax.set_axis_off()
        return
    y = np.arange(len(pts))
    wall = [r["wall_time"] for r in pts]
    cpu = [r["cpu_time"] for r in pts]
    ax.barh(y + 0.2, wall, height=0.4, color="tab:blue", label="wall time")
    ax.barh(y - 0.2, cpu, height=0.4, color="tab:gray", label="CPU time of the worker")
    names = [r["point"] + (f"  ({r['fallbacks']} fallbacks)" if r["fallbacks"] else "") for r in pts]
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("time of simulate, s")
    err = max(abs(r["force_rms"] - pts[0]["force_rms"]) for r in pts)
    ax.set_title(f"{pts[0]['family']}: the same errors (force RMS spread {err:.1e}),\n"
                 f"different cost", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, axis="x", alpha=0.25)


# ------------------------------------------------------------------- CLI
def cmd_study(args):
    import platform
    import sys
    import time
    if os.environ.get("OMP_NUM_THREADS") != "1":
        print("study: start the parent with OMP_NUM_THREADS=1 (workers pin it themselves; "
              "the parent's numpy was imported before it could be set)", file=sys.stderr)
    specs = build_specs(quick=args.quick)
    if args.scheduler:
        try:
            client = dask_client(args.scheduler)
        except ImportError as err:
            raise SystemExit(f"study: {err}") from None
        where = f"Dask cluster at {args.scheduler}"
    else:
        client = None
        n = args.workers if args.workers is not None else min(2, os.cpu_count() or 1)
        where = f"{n} local worker process(es)" if n else "the parent process"
    print(f"study: {len(specs)} runs on {where}")
    load0 = os.getloadavg()[0]
    start = time.perf_counter()
    try:
        rows = run_study(specs, workers=args.workers, client=client)
    finally:
        if client is not None:
            client.close()
    runtime = time.perf_counter() - start
    cmd = "OMP_NUM_THREADS=1 python -m skfem_contact study" + (" --quick" if args.quick else "")
    if args.out != "study_out":
        cmd += f" --out {args.out}"
    if args.clock != "wall":
        cmd += f" --clock {args.clock}"
    meta = dict(quick=args.quick, command=cmd, runtime=runtime, workers=where,
                machine=f"{platform.machine()}, {os.cpu_count()} cores, Python "
                        f"{platform.python_version()}; 1-minute load average {load0:.2f} at "
                        f"the start, {os.getloadavg()[0]:.2f} at the end")
    paths = write_outputs(rows, args.out, meta, clock=args.clock)
    for case in CASES:
        if any(r["case"] == case for r in rows):
            print(f"\n{_TITLES[case]}\n" + markdown_table(rows, case))
    print(f"\nstudy: {len(rows)} runs in {runtime:.1f} s; wrote " + ", ".join(paths))
    return rows


def register(subparsers):
    """Add the 'study' subcommand to the CLI's subparsers."""
    p = subparsers.add_parser(
        "study", help="work-precision study: error against wall time for each setting",
        description="Sweep mesh, dt/CFL, time parameters, mass, the impact law (velocity "
                    "jumps or mass redistribution) and the LCP "
                    "solver on the two bars, the sphere, the bar on a rigid wall and a block "
                    "sliding to rest with friction; write "
                    "study.csv, study.md and wp_*.png. Start it with OMP_NUM_THREADS=1.")
    p.add_argument("--quick", action="store_true", help="a small study (< 2 min on 2 cores)")
    p.add_argument("--out", default="study_out", help="output folder (default: study_out)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the Dask cluster at ADDRESS (needs skfem-contact[distributed])")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default min(2, cpus); 0 = in this process)")
    p.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                   help="time axis of the figures: wall time (default) or the worker's CPU "
                        "time (steadier on a machine shared with other work)")
    p.set_defaults(func=cmd_study)
