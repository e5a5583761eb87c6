"""The 'bench' command: what contact costs per step, and which LCP solver is fastest.

    OMP_NUM_THREADS=1 python -m skfem_contact bench [--json FILE] [--sizes 1e3,1e4,1e5]
                                                    [--steps 20] [--lcp] [--turning] [--profile N]

A benchmark script, not a test. The model is a square elastic block
(plane strain, floating frame) resting on a RigidPlane under gravity: from
t = 0 every node of its bottom face is in contact and the step solves the
complementarity problems every step. The *plain* model is the same mesh and
the same ``K*`` without the Contact (the block falls freely): the predictor
and the update only. For each size it reports the setup (``prepare``:
assembly, factorisations; the first step: contact operators) separately
from the median time per step over ``--steps`` steps after warm-up (the two
models alternate in blocks of ten steps, so the ratio is a same-run ratio), their
ratio, the time of one sparse solve with the factorised ``K*``, and the
exponent ``p`` of ``time ~ DOFs^p`` fitted on log-log.

``--turning`` adds a model whose contact rows turn every step: a spinning,
sliding elastic disk on the plane with every boundary vertex a check point
(4226 DOFs). Its operators are rebuilt every step from the kept unit-load
responses (no new solve unless a new DOF is touched); an impulse step costs no
second solve (the jump's deformation comes from the same responses).

``--many`` instead times scenes of many bodies: 10, 30 and 100 coarse elastic
disks (16-sided, radius 5 cm, E = 1 MPa) on a square grid in a box open at
the top (three planes), under gravity, with random velocities of 0.1 m/s,
the bottom row resting on the floor; every pair of disks and every disk and
wall paired by ``Scene(contacts="auto")`` (n (n - 1) / 2 + 3 n contacts, each
pair's checking both ways). Few
touch over the timed steps, so the cost is the broad phase's and the
free flight's: it reports the median ms/step against the number of bodies,
how many contacts were linearised per step, and the exponent ``p`` of
``time ~ bodies^p``.

``--solid`` instead times the block in 3D: a unit cube of ``n``^3 trilinear
hexahedra (3D elasticity, floating frame) on the plane z = 0, every bottom node
in contact, against the cube without the contact (``--solid-sizes``, default
1e4,1e5), with CPU and wall medians and the bare ``K*`` back-substitution.
``--factorisations SIZES`` adds ``K*`` factorised every way on offer (SuperLU
orderings, PARDISO, CHOLMOD, pyamg-preconditioned CG: factor s, solve ms, memory,
residual, change of the answer), and ``--lcp`` the LCP backends on the force
LCPs of a k x k x 2 slab (100, 400, 1024, 2025 rows; Lemke to 1100).

``--friction`` instead times a frictional step against a frictionless one on
the same block sliding at 2 m/s with mu = 0.3 (every bottom node slips).

``--lcp`` adds the LCP table: the median full-call time of ``solve_lcp``
(scaling, backend, exact active-set polish, residual check, any fallback)
for Lemke and each installed qpsolvers backend, on the LCPs that an actual
step of the block solves, with 10, 50 and 200 unknowns (bottom nodes), both
as captured (every row in contact) and with a planted half-active solution
on the same matrix.

BLAS threads are the command line's business, not this module's: importing
it changes nothing. ``python -m skfem_contact bench`` re-executes itself with
``OMP_NUM_THREADS=1`` when that is not set (numpy is loaded with the package,
before any command could pin it; see ``skfem_contact.__main__``); a run from
Python reports the setting it found in ``meta`` and warns when it is not 1.
"""
import numbers
import os
import sys

#: Material of the bench block (plane strain), SI.
BLOCK = dict(E=1.0e4, nu=0.3, rho=1.0, side=1.0, gravity=9.81)
LCP_SIZES = (10, 50, 200)


def thread_warning(stream=None):
    """Warn when ``OMP_NUM_THREADS`` is not 1: BLAS may then run several threads.

    Only reads the environment (the command line sets it, before numpy loads).
    Returns the warning text, or "" when the setting is in force.
    """
    omp = os.environ.get("OMP_NUM_THREADS")
    if omp == "1":
        return ""
    msg = (f"bench: OMP_NUM_THREADS is {omp!r}, not '1': BLAS may run several threads. "
           f"Start with OMP_NUM_THREADS=1 python -m skfem_contact bench")
    print(msg, file=stream or sys.stderr)
    return msg


# ------------------------------------------------------------------ model
def block_nx(dofs):
    """Elements per side of the square block with about ``dofs`` DOFs: 2 (nx + 1)^2."""
    return max(2, int(round((dofs / 2.0) ** 0.5)) - 1)


def block_scene(nx, ny=None, contact=True, width=None):
    """The block (``nx`` x ``ny`` quads) on the plane y = 0 under gravity; no Contact if not ``contact``."""
    import skfem_contact as sc
    from ..model.meshes import bar
    ny = nx if ny is None else ny
    width = BLOCK["side"] if width is None else width
    body = sc.ElasticBody(bar(width, width * ny / nx, nx, ny),
                          sc.Material(E=BLOCK["E"], nu=BLOCK["nu"], rho=BLOCK["rho"]),
                          model="plane_strain", name="block")
    plane = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    contacts = [sc.Contact(body, plane, surface_a="bottom")] if contact else []
    return sc.Scene([body], contacts=contacts, gravity=(0.0, -BLOCK["gravity"]))


def block_dt():
    """One hundredth of the wave transit time of the block: it stays pressed on the plane
    for about 200 steps (the sudden load's force first falls to zero at 2 H / c)."""
    c = (BLOCK["E"] / BLOCK["rho"]) ** 0.5
    return BLOCK["side"] / c / 100.0


def _median(x):
    import numpy as np
    return float(np.median(x)) if len(x) else float("nan")


#: Timed steps per block when the contact and plain models alternate.
BLOCK_STEPS = 10


class StepClock:
    """A prepared scene whose :func:`skfem_contact.evolve` steps run under the clock.

    ``run(n)`` takes ``n`` steps and records their wall and process CPU times
    (``timed=False``: steps that only warm the caches up). ``summary()`` gives
    ``prepare_s``, ``first_step_s``, ``warmup_s`` (list), ``setup_s``,
    ``median_step_s``, ``mean_step_s``, ``min_step_s``, ``step_s`` (list),
    ``median_step_cpu_s`` (less sensitive to other load on the machine),
    ``lcp_steps``, ``active_rows_min``, ``impulse_steps`` (steps with any
    S > 0), ``operator_builds``, ``rows_mean`` and ``contacts_linearised_mean``
    (the gap rows and the contacts the broad phase kept, at each step's end).
    """

    def __init__(self, scene, dt):
        import time

        import skfem_contact as sc
        t0 = time.perf_counter()
        self.stepper, state, geom = sc.prepare(scene, dt)
        self.prepare_s = time.perf_counter() - t0
        self.gen = sc.evolve(self.stepper, state, geom)
        self.times, self.cpu, self.untimed = [], [], []
        self.lcp, self.active, self.jumps = 0, [], 0
        self.rows, self.linearised = [], []

    def run(self, n, timed=True):
        import time

        import numpy as np
        _whole("n", n, minimum=0)
        for _ in range(n):
            t0, c0 = time.perf_counter(), time.process_time()
            _, report, geom = next(self.gen)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            if not timed:
                self.untimed.append(wall)
                continue
            self.times.append(wall)
            self.cpu.append(cpu)
            self.lcp += bool(report.lcp_solved)
            self.active.append(int((report.P > 0).sum()) if report.P.size else 0)
            self.jumps += bool(report.S.size and (report.S > 0).any())
            self.rows.append(int(geom.size))
            self.linearised.append(int(np.unique(geom.contact_of_row).size))

    def summary(self):
        t = self.times
        return dict(prepare_s=self.prepare_s, first_step_s=self.untimed[0],
                    warmup_s=self.untimed[1:], setup_s=self.prepare_s + self.untimed[0],
                    median_step_s=_median(t), mean_step_s=sum(t) / len(t), min_step_s=min(t),
                    step_s=t, median_step_cpu_s=_median(self.cpu), lcp_steps=self.lcp,
                    active_rows_min=min(self.active) if self.active else 0,
                    impulse_steps=self.jumps,
                    operator_builds=getattr(self.stepper, "operator_builds", None),
                    rows_mean=sum(self.rows) / len(t),
                    contacts_linearised_mean=sum(self.linearised) / len(t))


def time_pair(scenes, dt, steps, warmup=3, block=BLOCK_STEPS):
    """Time ``scenes`` (a list of scenes) over ``steps`` steps each, in alternating blocks.

    After ``warmup`` untimed steps each, the scenes take turns: ``block`` timed
    steps each, every block after the first opened by one untimed step that
    brings that model's factors back into the caches. So a drift in the
    machine's speed hits every scene alike, and the ratio of their medians is
    a same-run ratio. Returns the :class:`StepClock` of each scene.
    """
    if not scenes:
        raise ValueError("scenes must list at least one Scene")
    for name, value in (("steps", steps), ("warmup", warmup), ("block", block)):
        _whole(name, value)
    clocks = [StepClock(sc_, dt) for sc_ in scenes]
    for c in clocks:
        c.run(warmup, timed=False)
    done = 0
    while done < steps:
        n = min(block, steps - done)
        for c in clocks:
            if done:
                c.run(1, timed=False)
            c.run(n)
        done += n
    return clocks


def _whole(name, value, minimum=1):
    """Raise ``ValueError`` naming ``name`` unless ``value`` is a whole number >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be a whole number >= {minimum}, got {value!r}")


def _pair_result(cc, pc):
    """The contact and plain summaries of two clocks and the ratio of their medians."""
    contact, plain = cc.summary(), pc.summary()
    return dict(contact=contact, plain=plain, ratio=contact["median_step_s"] / plain["median_step_s"],
                cpu_ratio=contact["median_step_cpu_s"] / plain["median_step_cpu_s"])


def time_solves(stepper, repeats=7):
    """Median time of one solve with the factorised ``K*``: the LU solve, and the
    mean-axis constrained solve (eq. 94) that the predictor applies."""
    import time

    import numpy as np
    n = stepper.Kstar.shape[0]
    b = np.random.default_rng(0).standard_normal(n)
    kss = stepper.kss
    raw = getattr(kss, "raw_solve", None)
    if raw is None:   # the solver's internals changed: factorise K* the same way
        import scipy.sparse.linalg as spla
        raw = spla.splu(stepper.Kstar.tocsc(), permc_spec="MMD_AT_PLUS_A").solve
    out = {}
    for name, f in (("kstar_solve_s", raw), ("constrained_solve_s", kss.solve)):
        f(b)
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f(b)
            ts.append(time.perf_counter() - t0)
        out[name] = _median(ts)
    return out


def bench_size(target, steps=20, warmup=3, profile=None):
    """Contact and plain step timings of the block with about ``target`` DOFs.

    With a ``cProfile.Profile`` as ``profile``, ``steps`` more contact steps run
    under it afterwards (so the profiler's overhead stays out of the timings).
    """
    nx = block_nx(target)
    dt = block_dt()
    cc, pc = time_pair([block_scene(nx), block_scene(nx, contact=False)], dt, steps, warmup)
    if profile is not None:
        profile.enable()
        cc.run(steps, timed=False)
        profile.disable()
    return dict(target_dofs=int(float(target)), nx=nx, dofs=int(pc.stepper.Kstar.shape[0]),
                contact_rows=nx + 1, dt=dt, steps=steps, warmup=warmup, **_pair_result(cc, pc),
                **time_solves(cc.stepper))


def disk_scene(nrefs, contact=True):
    """A spinning, sliding elastic disk (radius 1) just touching the plane y = 0 under gravity.

    Every boundary vertex is a check point, so the rows turn with the disk and
    new ones close as it rolls over its polygonal boundary.
    """
    import skfem
    import skfem_contact as sc
    _whole("nrefs", nrefs)
    body = sc.ElasticBody(skfem.MeshTri.init_circle(nrefs).translated((0.0, 1.0)),
                          sc.Material(E=BLOCK["E"], nu=BLOCK["nu"], rho=BLOCK["rho"]),
                          model="plane_strain", velocity=(0.5, 0.0), angular_velocity=-2.0,
                          name="disk")
    contacts = [sc.Contact(body, sc.RigidPlane())] if contact else []
    return sc.Scene([body], contacts=contacts, gravity=(0.0, -BLOCK["gravity"]))


def bench_turning(nrefs=5, steps=60, warmup=3, dt=2e-3):
    """Contact and plain step timings of :func:`disk_scene`: contact rows that turn every step."""
    cc, pc = time_pair([disk_scene(nrefs), disk_scene(nrefs, contact=False)], dt, steps, warmup)
    return dict(nrefs=nrefs, dofs=int(cc.stepper.system.n_dofs), dt=dt, steps=steps,
                check_points=int(cc.stepper.system.scene.contacts[0].check_vertices.size),
                solves=int(cc.stepper.kmob.solves), **_pair_result(cc, pc))


def turning_line(r):
    c, p = r["contact"], r["plain"]
    return (f"turning contact (spinning disk, {r['dofs']} DOFs, {r['check_points']} check points, "
            f"{r['steps']} steps of {r['dt'] * 1e3:g} ms): contact {1e3 * c['median_step_s']:.3f} "
            f"ms/step, plain {1e3 * p['median_step_s']:.3f} ms/step, ratio {r['ratio']:.2f}; "
            f"operators rebuilt {c['operator_builds']} times with {r['solves']} solves in all; "
            f"impulses on {c['impulse_steps']}/{r['steps']} steps; CPU ratio {r['cpu_ratio']:.2f}")


def fit_exponent(x, y):
    """Slope of ``log y`` against ``log x`` (nan with fewer than two points)."""
    import numpy as np
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 2:
        return float("nan")
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


# -------------------------------------------------------------- many bodies
#: The disks of ``bench --many`` (SI): coarse (init_circle level 2: 16 sides), soft.
DISKS = dict(E=1.0e6, nu=0.3, rho=1000.0, radius=0.05, refs=2, gap=0.2, speed=0.1, gravity=9.81)
MANY_COUNTS = (10, 30, 100)


def disk_box_scene(n, seed=0, refs=None, damping=(0.0, 0.0), contacts="auto", top=False):
    """``n`` elastic disks on a square grid in a box, every pair paired automatically.

    The grid has ``ceil(sqrt(n))`` columns at a pitch of ``2 R (1 + gap)``; the
    bottom row rests on the floor (y = 0), the walls are ``gap R`` beside the
    outer columns, and ``top=True`` closes the box one pitch above the top row.
    Each disk gets a random velocity of ``speed`` m/s (per component, normal;
    ``seed``); gravity acts downwards. ``contacts="hand"`` builds the same
    contacts by hand, in the order :func:`skfem_contact.model.contact.auto_contacts`
    uses (for comparison with ``"auto"``).
    """
    import numpy as np
    import skfem
    import skfem_contact as sc
    _whole("n", n)
    p = DISKS
    refs = p["refs"] if refs is None else refs
    _whole("refs", refs)
    R = p["radius"]
    rng = np.random.default_rng(seed)
    cols = int(np.ceil(np.sqrt(n)))
    pitch = 2.0 * R * (1.0 + p["gap"])
    mesh = skfem.MeshTri.init_circle(refs).scaled(R)
    mat = sc.Material(E=p["E"], nu=p["nu"], rho=p["rho"])
    bodies = []
    for i in range(n):
        row, col = divmod(i, cols)
        centre = (pitch * (col + 0.5), R + pitch * row)
        bodies.append(sc.ElasticBody(mesh.translated(centre), mat, model="plane_strain",
                                     velocity=tuple(p["speed"] * rng.standard_normal(2)),
                                     damping=damping, name=f"disk {i}"))
    width = cols * pitch
    walls = [sc.RigidPlane((0.0, 0.0), (0.0, 1.0), name="floor"),
             sc.RigidPlane((0.0, 0.0), (1.0, 0.0), name="left"),
             sc.RigidPlane((width, 0.0), (-1.0, 0.0), name="right")]
    if top:
        rows = -(-n // cols)
        walls.append(sc.RigidPlane((0.0, pitch * rows + R), (0.0, -1.0), name="top"))
    gravity = (0.0, -p["gravity"])
    if contacts == "auto":
        return sc.Scene(bodies, contacts="auto", obstacles=walls, gravity=gravity)
    if contacts != "hand":
        raise ValueError(f"contacts must be 'auto' or 'hand', got {contacts!r}")
    pairs = [sc.Contact(a, b, passes=2) for i, a in enumerate(bodies) for b in bodies[i + 1:]]
    return sc.Scene(bodies, pairs + [sc.Contact(b, w) for b in bodies for w in walls], gravity=gravity)


def disk_box_dt(refs=None):
    """The step at CFL 1 of the bench disks: shortest facet over the dilatational wave speed, s."""
    import numpy as np
    import skfem_contact as sc
    p = DISKS
    refs = p["refs"] if refs is None else refs
    h = 2.0 * p["radius"] * np.sin(np.pi / (4 * 2 ** refs))
    lam, mu = sc.Material(E=p["E"], nu=p["nu"], rho=p["rho"]).lame("plane_strain")
    return float(h / np.sqrt((lam + 2.0 * mu) / p["rho"]))


def bench_many(counts=MANY_COUNTS, steps=20, warmup=3, profile=None):
    """Median ms/step of :func:`disk_box_scene` against the number of disks, and the exponent.

    With a ``cProfile.Profile`` as ``profile``, the timed steps of the largest
    count run under it (the timings then include its overhead).
    """
    counts = list(counts)
    if not counts:
        raise ValueError("counts must list at least one number of bodies")
    for n in counts:
        _whole("counts", n)
    _whole("steps", steps)
    _whole("warmup", warmup)
    dt = disk_box_dt()
    out = []
    for k, n in enumerate(counts):
        scene = disk_box_scene(n)
        clock = StepClock(scene, dt)
        clock.run(warmup, timed=False)
        if profile is not None and k == len(counts) - 1:
            profile.enable()
        clock.run(steps)
        if profile is not None and k == len(counts) - 1:
            profile.disable()
        out.append(dict(bodies=n, contacts=len(scene.contacts), **clock.summary()))
    return dict(dt=dt, steps=steps, warmup=warmup, counts=out,
                exponent=fit_exponent(counts, [r["median_step_s"] for r in out]))


def many_table(res):
    heads = [("bodies", 6), ("contacts", 8), ("linearised/step", 15), ("rows/step", 9),
             ("LCP steps", 9), ("setup s", 8), ("ms/step median (mean)", 21)]
    lines = [" | ".join(f"{h:>{w}}" for h, w in heads)]
    lines.append("-" * len(lines[0]))
    for r in res["counts"]:
        cells = [f"{r['bodies']}", f"{r['contacts']}", f"{r['contacts_linearised_mean']:.1f}",
                 f"{r['rows_mean']:.1f}", f"{r['lcp_steps']}/{res['steps']}", f"{r['setup_s']:.2f}",
                 f"{1e3 * r['median_step_s']:.3f} ({1e3 * r['mean_step_s']:.3f})"]
        lines.append(" | ".join(f"{x:>{w}}" for x, (_, w) in zip(cells, heads)))
    lines.append(f"time per step ~ bodies^p: p = {res['exponent']:.2f} (fit of log ms/step on "
                 f"log bodies, {res['steps']} steps of {1e3 * res['dt']:.3g} ms after {res['warmup']})")
    return "\n".join(lines)


# -------------------------------------------------------------------- LCPs
def capture_lcps(m):
    """The LCPs ``(M, q)`` that one contact step of a block with ``m`` bottom nodes solves.

    ``solve_lcp`` as seen by the stepper is wrapped for one step, with the stepper's
    guessed active sets off (``warm_tries = 0``: they answer most problems without
    calling it); the first
    captured problem of size ``m`` is the force LCP ``(-Q11, -G3p)``. Falls
    back to a random PSD matrix (and says so) if nothing of size ``m`` came by.
    """
    ny = max(2, min(m - 1, 20))
    return _capture(block_scene(m - 1, ny=ny), m)


def capture_solid_lcps(m):
    """The force LCP of one contact step of a 3D slab whose bottom face has about ``m``
    nodes (``k`` x ``k`` x 2 hexahedra, (k + 1)^2 rows): see :func:`capture_lcps`."""
    k = max(2, int(round(m ** 0.5)) - 1)
    return _capture(solid_scene(k, nz=2), (k + 1) ** 2)


def _capture(scene, m):
    import numpy as np

    import skfem_contact as sc
    from ..dynamics import step as step_mod
    stepper, state, geom = sc.prepare(scene, block_dt())
    stepper.warm_tries = 0
    seen = []
    orig = step_mod.solve_lcp

    def spy(M, q, *a, **kw):
        seen.append((np.array(M, float), np.array(q, float)))
        return orig(M, q, *a, **kw)

    step_mod.solve_lcp = spy
    try:
        next(sc.evolve(stepper, state, geom))
    finally:
        step_mod.solve_lcp = orig
    for M, q in seen:
        if q.size == m:
            return M, q, "block step: -Q11, -G3p"
    rng = np.random.default_rng(m)
    A = rng.standard_normal((m, m))
    return A @ A.T / m, -rng.random(m), "random PSD (no step LCP captured)"


def planted(M, seed=0):
    """``q`` with a known half-active solution on ``M``: ``w = M z + q``, z, w >= 0, z.w = 0."""
    import numpy as np
    rng = np.random.default_rng(seed)
    m = M.shape[0]
    act = rng.random(m) < 0.5
    scale = float(np.abs(np.diag(M)).mean())
    z = np.where(act, rng.uniform(0.5, 1.5, m), 0.0)
    w = np.where(act, 0.0, rng.uniform(0.5, 1.5, m) * scale)
    return w - M @ z


def lcp_solvers():
    """Lemke, each installed qpsolvers backend, and OSQP at looser tolerances."""
    from ..lcp import available_solvers
    out = [(s, None) for s in available_solvers()]
    if "osqp" in available_solvers():
        out += [("osqp", {"eps_abs": e, "eps_rel": e}) for e in (1e-4, 1e-6)]
    return out


def bench_lcp(sizes=LCP_SIZES, repeats=None, capture=capture_lcps):
    """Rows of median ``solve_lcp`` call times and residuals per (size, problem, solver), on
    the LCPs of ``capture(size)`` (:func:`capture_lcps`, :func:`capture_solid_lcps`)."""
    import time

    from ..errors import SkfemContactError
    from ..lcp import lcp_residual, solve_lcp
    rows = []
    for m in sizes:
        M, q_step, source = capture(m)
        m = q_step.size
        reps = repeats or (15 if m <= 50 else 5 if m <= 300 else 3)
        for prob, q in (("as captured", q_step), ("planted half-active", planted(M))):
            for solver, opts in lcp_solvers():
                name = solver if opts is None else f"{solver} eps={opts['eps_abs']:g}"
                row = dict(n=m, problem=prob, source=source, solver=name)
                if solver == "lemke" and m > LEMKE_MAX_ROWS:
                    rows.append(dict(row, status=f"skipped (> {LEMKE_MAX_ROWS} rows)",
                                     median_s=float("nan")))
                    continue
                try:
                    ts = []
                    for _ in range(reps):
                        t0 = time.perf_counter()
                        sol = solve_lcp(M, q, solver=solver, options=opts)
                        ts.append(time.perf_counter() - t0)
                except (SkfemContactError, ValueError) as err:
                    row.update(status=f"failed: {err}", median_s=float("nan"))
                    rows.append(row)
                    continue
                row.update(status="ok", median_s=_median(ts), min_s=min(ts),
                           residual=float(lcp_residual(M, q, sol.z)),
                           raw_residual=float(sol.first_residual), answered_by=sol.solver,
                           fell_back=bool(sol.fell_back), polished=bool(sol.polished),
                           active=int(sol.active.sum()), iterations=int(sol.iterations))
                rows.append(row)
    return rows


# ------------------------------------------------------------ contact shapes
#: The shapes of ``bench --shapes`` and the DOF counts they run at by default (``--shape-sizes``).
SHAPES = ("flat", "patches", "rolling", "cfl7")
SHAPE_SIZES = (1e3, 1e4)
#: Rigid rollers under the ``patches`` block: one separate contact patch each.
ROLLERS = 8


def flat_scene(dofs, contact=True):
    """A 1.2 x 0.4 block (3:1 Q1 elements, about ``dofs`` DOFs) resting along its long
    face on the plane y = 0 under gravity: every bottom node in contact."""
    ny = max(2, int(round((dofs / 6.0) ** 0.5)) - 1)
    return block_scene(3 * ny, ny, contact=contact, width=1.2)


def patches_scene(dofs, contact=True):
    """The square block on :data:`ROLLERS` rigid disks (radius 1/8 of the side), each under
    a bottom node that it touches at t = 0: as many separate patches, each its own contact,
    that grow as the block settles under gravity."""
    import skfem_contact as sc
    nx = block_nx(dofs)
    scene = block_scene(nx, contact=False)
    body, side = scene.bodies[0], BLOCK["side"]
    r = side / 8.0
    xs = [round((0.5 + k) * nx / ROLLERS) * side / nx for k in range(ROLLERS)]
    contacts = [sc.Contact(body, sc.RigidDisk(center=(x, -r), radius=r), surface_a="bottom")
                for x in xs] if contact else []
    return sc.Scene([body], contacts=contacts, gravity=scene.gravity)


def _disk_refs(dofs):
    """The ``init_circle`` refinement whose disk comes closest to ``dofs`` DOFs (x4 a level)."""
    import numpy as np
    # 4226 DOFs at 5 refinements (see bench_turning)
    return int(max(2, round(5 + np.log(dofs / 4226.0) / np.log(4.0))))


def cfl_dt(scene, cfl):
    """The step of Courant number ``cfl`` (dilatational wave, shortest edge) on ``scene``."""
    from ..dynamics.simulate import courant_number
    return cfl * courant_number(scene, 1.0)[1]


def shape_scenes(shape, dofs):
    """``(contact scene, plain scene, dt)`` of one ``shape`` of :data:`SHAPES` at about ``dofs``.

    The rolling disk steps at Courant number 1 (its rows turn with it every step
    whatever the step; ``bench --turning`` is the same disk at a large fixed step)."""
    if shape == "flat":
        return flat_scene(dofs), flat_scene(dofs, contact=False), block_dt()
    if shape == "patches":
        return patches_scene(dofs), patches_scene(dofs, contact=False), block_dt()
    if shape == "rolling":
        n = _disk_refs(dofs)
        scene = disk_scene(n)
        return scene, disk_scene(n, contact=False), cfl_dt(scene, 1.0)
    if shape == "cfl7":
        nx = block_nx(dofs)
        scene = block_scene(nx)
        return scene, block_scene(nx, contact=False), cfl_dt(scene, 7.0)
    raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")


def bench_shape(shape, dofs, steps=20, warmup=3):
    """Contact and plain step timings of one shape at about ``dofs`` DOFs, with the bare
    back-substitution of the same factorised ``K*`` (the plain step's floor)."""
    contact, plain, dt = shape_scenes(shape, dofs)
    cc, pc = time_pair([contact, plain], dt, steps, warmup)
    rows = cc.summary()["rows_mean"]
    return dict(shape=shape, target_dofs=int(float(dofs)), dofs=int(cc.stepper.system.n_dofs),
                dt=dt, steps=steps, warmup=warmup, rows_mean=rows,
                pattern_builds=int(cc.stepper.kmob.pattern_builds), **_pair_result(cc, pc),
                **time_solves(cc.stepper))


def bench_shapes(shapes=SHAPES, sizes=SHAPE_SIZES, steps=20, warmup=3, stream=None):
    """:func:`bench_shape` for every shape and size; one line per run as it ends."""
    for shape in shapes:
        if shape not in SHAPES:
            raise ValueError(f"shapes must name some of {SHAPES}, got {shape!r}")
    out = []
    for shape in shapes:
        for dofs in sizes:
            r = bench_shape(shape, dofs, steps=steps, warmup=warmup)
            out.append(r)
            if stream is not None:
                print(f"bench: {shape} at {r['dofs']} DOFs: ratio {r['ratio']:.2f}", file=stream,
                      flush=True)
    return out


def shapes_table(rows):
    """The shapes' table: contact and plain ms/step, their ratio, the bare K* solve (one
    back-substitution with the factorised ``K*``: the plain step's floor), and below it
    what the columns mean."""
    heads = [("shape", 8), ("DOFs", 7), ("rows", 6), ("contact ms/step", 15), ("plain ms/step", 13),
             ("ratio (CPU)", 12), ("bare K* solve ms", 16), ("plain/solve", 11), ("LCP steps", 9),
             ("S>0 steps", 9), ("op. builds (patterns)", 21)]
    lines = [" | ".join(f"{h:>{w}}" for h, w in heads)]
    lines.append("-" * len(lines[0]))
    for r in rows:
        c, p, n = r["contact"], r["plain"], r["steps"]
        cells = [r["shape"], f"{r['dofs']}", f"{r['rows_mean']:.0f}", _ms(c["median_step_s"]).strip(),
                 _ms(p["median_step_s"]).strip(), f"{r['ratio']:.2f} ({r['cpu_ratio']:.2f})",
                 _ms(r["kstar_solve_s"]).strip(), f"{p['median_step_s'] / r['kstar_solve_s']:.2f}",
                 f"{c['lcp_steps']}/{n}", f"{c['impulse_steps']}/{n}",
                 f"{c['operator_builds']} ({r.get('pattern_builds', '-')})"]
        lines.append(" | ".join(f"{x:>{w}}" for x, (_, w) in zip(cells, heads)))
    lines.append("bare K* solve: the median of one back-substitution with the contact model's "
                 "factorised K* (no constraint, no mat-vec), the plain step's floor; plain/solve: "
                 "the plain step over it. op. builds: contact operators built, with in brackets "
                 "the row sparsity patterns set up for them (a build on a kept pattern is the "
                 "small dense products only).")
    return "\n".join(lines)


# ----------------------------------------------------------------- report
def _ms(x):
    return f"{1e3 * x:9.3f}"


def step_table(res):
    heads = [("DOFs", 7), ("rows", 5), ("setup s = prepare + 1st step", 28),
             ("contact ms/step (mean)", 22), ("plain ms/step (mean)", 20), ("ratio (CPU)", 12),
             ("K* solve ms", 11), ("constr. solve ms", 16), ("LCP steps", 9), ("S>0 steps", 9),
             ("min active", 10), ("op. builds", 10)]
    lines = [" | ".join(f"{h:>{w}}" for h, w in heads)]
    lines.append("-" * len(lines[0]))
    for r in res["sizes"]:
        c, p, n = r["contact"], r["plain"], r["steps"]
        cells = [f"{r['dofs']}", f"{r['contact_rows']}",
                 f"{c['setup_s']:.3f} = {c['prepare_s']:.3f} + {c['first_step_s']:.3f}",
                 f"{1e3 * c['median_step_s']:.3f} ({1e3 * c['mean_step_s']:.3f})",
                 f"{1e3 * p['median_step_s']:.3f} ({1e3 * p['mean_step_s']:.3f})",
                 f"{r['ratio']:.2f} ({r['cpu_ratio']:.2f})", f"{1e3 * r['kstar_solve_s']:.3f}",
                 f"{1e3 * r['constrained_solve_s']:.3f}", f"{c['lcp_steps']}/{n}",
                 f"{c['impulse_steps']}/{n}", f"{c['active_rows_min']}", f"{c['operator_builds']}"]
        lines.append(" | ".join(f"{x:>{w}}" for x, (_, w) in zip(cells, heads)))
    e = res["exponents"]
    lines.append(f"time per step ~ DOFs^p: contact p = {e['contact']:.2f}, plain p = {e['plain']:.2f}, "
                 f"K* solve p = {e['kstar_solve']:.2f}; plain setup: "
                 + ", ".join(f"{r['plain']['setup_s']:.3f} s" for r in res["sizes"]))
    return "\n".join(lines)


def lcp_table(rows):
    head = (f"{'n':>4} | {'problem':20} | {'solver':16} | {'median ms':>9} | {'residual':>8} | "
            f"{'raw resid.':>10} | {'answered by':11} | active")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['n']:4d} | {r['problem']:20} | {r['solver']:16} | {r['status']}")
            continue
        lines.append(f"{r['n']:4d} | {r['problem']:20} | {r['solver']:16} | {_ms(r['median_s'])} | "
                     f"{r['residual']:8.1e} | {r['raw_residual']:10.1e} | "
                     f"{r['answered_by'] + (' (fb)' if r['fell_back'] else ''):11} | {r['active']}")
    ok = [r for r in rows if r["status"] == "ok"]
    for key in dict.fromkeys((r["n"], r["problem"]) for r in ok):
        best = sorted((r for r in ok if (r["n"], r["problem"]) == key), key=lambda r: r["median_s"])
        lines.append(f"fastest, n={key[0]} {key[1]}: " + ", ".join(
            f"{r['solver']} {1e3 * r['median_s']:.3f} ms" for r in best[:3]))
    return "\n".join(lines)


def run_bench(sizes=(1e3, 1e4, 1e5), steps=20, warmup=3, lcp=False, lcp_only=False,
              profile=0, stream=None, turning=False):
    """Run the benchmark and return its result dict (what ``--json`` writes)."""
    import platform

    import numpy as np
    import scipy
    stream = stream or sys.stdout
    note = thread_warning()
    res = dict(meta=dict(python=platform.python_version(), numpy=np.__version__,
                         scipy=scipy.__version__, machine=platform.machine(),
                         cpus=os.cpu_count(), omp_num_threads_at_start=os.environ.get("OMP_NUM_THREADS"),
                         thread_warning=note, model=dict(BLOCK, dt=block_dt()),
                         load_average_at_start=os.getloadavg()[0],
                         steps=steps, warmup=warmup),
               sizes=[], exponents={}, lcp=[])
    if not lcp_only:
        prof = None
        for k, target in enumerate(sizes):
            if profile and k == len(sizes) - 1:
                import cProfile
                prof = cProfile.Profile()
            r = bench_size(target, steps=steps, warmup=warmup, profile=prof)
            res["sizes"].append(r)
            print(f"bench: {r['dofs']} DOFs: contact {1e3 * r['contact']['median_step_s']:.3f} ms/step, "
                  f"plain {1e3 * r['plain']['median_step_s']:.3f} ms/step", file=stream, flush=True)
        d = [r["dofs"] for r in res["sizes"]]
        res["exponents"] = {k: fit_exponent(d, [r[k]["median_step_s"] for r in res["sizes"]])
                            for k in ("contact", "plain")}
        res["exponents"]["kstar_solve"] = fit_exponent(d, [r["kstar_solve_s"] for r in res["sizes"]])
        print("\nBlock on a rigid plane under gravity, contact on the whole bottom face; "
              f"median of {steps} steps after {warmup} warm-up steps, the two models "
              f"alternating in blocks of {BLOCK_STEPS}\n" + step_table(res),
              file=stream)
        if prof is not None:
            import io
            import pstats
            buf = io.StringIO()
            st = pstats.Stats(prof, stream=buf)
            st.sort_stats("tottime").print_stats(profile)
            st.sort_stats("cumulative").print_stats(profile)
            res["profile"] = buf.getvalue()
            print(f"\ncProfile of {steps} contact steps (after the timed ones) at {res['sizes'][-1]['dofs']} DOFs:\n"
                  + buf.getvalue(), file=stream)
    if turning:
        res["turning"] = bench_turning()
        print(turning_line(res["turning"]), file=stream)
    if lcp or lcp_only:
        res["lcp"] = bench_lcp()
    res["meta"]["load_average_at_end"] = os.getloadavg()[0]
    print(f"bench: 1-minute load average {res['meta']['load_average_at_start']:.2f} at the start, "
          f"{res['meta']['load_average_at_end']:.2f} at the end ({os.cpu_count()} cores)",
          file=stream)
    if lcp or lcp_only:
        print("\nsolve_lcp full-call time (scaling, backend, polish, check, fallback) on "
              "the block's LCPs\n" + lcp_table(res["lcp"]), file=stream)
    return res


def _numbers(text, kind, flag, least, what):
    """``text``, numbers separated by commas, as a list of ``kind`` >= ``least``, or exit
    naming ``flag``."""
    try:
        out = [kind(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise SystemExit(f"bench: {flag} must be {what} separated by commas, got {text!r}") from None
    if not out or min(out) < least:
        raise SystemExit(f"bench: {flag} must list {what} >= {least}, got {text!r}")
    return out


def _sizes(text):
    return _numbers(text, float, "--sizes", 8, "DOF counts")


def _shape_names(text):
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    bad = [t for t in names if t not in SHAPES]
    if bad or not names:
        raise SystemExit(f"bench: --shape-names must list some of {','.join(SHAPES)}, got {text!r}")
    return names


def _counts(text):
    return _numbers(text, int, "--bodies", 1, "body counts")


def cmd_bench(args):
    import json
    if args.steps < 1 or args.warmup < 1:
        raise SystemExit("bench: --steps and --warmup must be >= 1 (the first step builds "
                         "the contact operators and is reported as setup)")
    if args.many:
        prof = None
        if args.profile:
            import cProfile
            prof = cProfile.Profile()
        res = {"many": bench_many(counts=_counts(args.bodies), steps=args.steps, warmup=args.warmup,
                                  profile=prof)}
        print("Elastic disks in a box, paired with contacts='auto'; median of "
              f"{args.steps} steps\n" + many_table(res["many"]))
        if prof is not None:
            import io
            import pstats
            buf = io.StringIO()
            pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(args.profile)
            res["profile"] = buf.getvalue()
            print(f"\ncProfile of the timed steps at {res['many']['counts'][-1]['bodies']} bodies:\n"
                  + buf.getvalue())
    elif args.shapes:
        res = {"shapes": bench_shapes(shapes=_shape_names(args.shape_names),
                                      sizes=_sizes(args.shape_sizes), steps=args.steps,
                                      warmup=args.warmup, stream=sys.stdout)}
        print("\nContact shapes (flat: 1.2 x 0.4 block on its long face; patches: a block on "
              f"{ROLLERS} rigid rollers; rolling: a spinning, sliding disk; cfl7: the block at "
              f"Courant number 7); median of {args.steps} steps, the contact and plain models "
              f"alternating in blocks of {BLOCK_STEPS}\n" + shapes_table(res["shapes"]))
    elif args.solid:
        res = cmd_solid(args)
    elif args.friction:
        res = cmd_friction(args)
    elif args.effects:
        from .effects_bench import paper_bar_step, print_effects, run_effects
        res = {"effects": run_effects(), "paper_bar": paper_bar_step()}
        print_effects(res["effects"])
        pb = res["paper_bar"]
        print(f"paper's bar impact, {pb['elements']} quads, {pb['steps']} steps: "
              f"{pb['loop_ms']:.3f} ms per step ({pb['total_ms']:.3f} ms with assembly and setup)")
    else:
        res = run_bench(sizes=_sizes(args.sizes), steps=args.steps, warmup=args.warmup,
                        lcp=args.lcp, lcp_only=args.lcp_only, profile=args.profile,
                        turning=args.turning)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2, default=float)
        print(f"bench: wrote {args.json}")
    return res


def register(subparsers):
    """Add the 'bench' subcommand to the CLI's subparsers."""
    p = subparsers.add_parser(
        "bench", help="benchmark: time per step with and without contact, LCP solvers",
        description="Time the step of a block pressed on a rigid plane (contact every step) "
                    "against the same model without contact. Start with OMP_NUM_THREADS=1.")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    p.add_argument("--sizes", default="1e3,1e4,1e5", help="approximate DOF counts (default 1e3,1e4,1e5)")
    p.add_argument("--steps", type=int, default=20, help="timed steps per size (default 20)")
    p.add_argument("--warmup", type=int, default=3, help="untimed steps first (default 3)")
    p.add_argument("--lcp", action="store_true", help="also time solve_lcp per backend (10/50/200 unknowns)")
    p.add_argument("--lcp-only", action="store_true", help="only the LCP table")
    p.add_argument("--turning", action="store_true",
                   help="also time a spinning disk on the plane (rows that turn and close every step)")
    p.add_argument("--profile", type=int, default=0, metavar="N",
                   help="cProfile --steps more contact steps at the largest size; print the top N")
    p.add_argument("--many", action="store_true",
                   help="instead: disks in a box paired automatically, ms/step against the body count")
    p.add_argument("--bodies", default=",".join(map(str, MANY_COUNTS)),
                   help="with --many: numbers of disks (default 10,30,100)")
    p.add_argument("--shapes", action="store_true",
                   help="instead: contact against plain step for each contact shape (flat face, "
                        "separate patches, rolling disk, CFL 7), with the bare K* solve")
    p.add_argument("--shape-sizes", default=",".join(f"{x:g}" for x in SHAPE_SIZES),
                   help="with --shapes: approximate DOF counts (default 1e3,1e4; add 1e5 for the big runs, "
                        "about 35 s and 2 GB a shape there)")
    p.add_argument("--shape-names", default=",".join(SHAPES),
                   help=f"with --shapes: which shapes (default {','.join(SHAPES)})")
    p.add_argument("--effects", action="store_true",
                   help="instead: one line per effect, the time its switch saves")
    p.add_argument("--solid", action="store_true",
                   help="instead: the 3D block (unit cube of hexahedra) on a plane, contact against "
                        "plain step, with the bare K* solve; with --lcp the 3D LCPs")
    p.add_argument("--solid-sizes", default=",".join(f"{x:g}" for x in SOLID_SIZES),
                   help="with --solid: approximate DOF counts (default 1e4,1e5; '' for none)")
    p.add_argument("--factorisations", default="", metavar="SIZES",
                   help="with --solid: also factorise the block's K* every way on offer at these "
                        "DOF counts (splu orderings, pypardiso, CHOLMOD, pyamg-CG, as installed)")
    add_friction_option(p)
    p.set_defaults(func=cmd_bench)


# ------------------------------------------------------------------ friction
#: The sliding block of ``--friction``: Coulomb's mu and the initial sliding speed (m/s).
FRICTION = dict(mu=0.3, v0=2.0)


def friction_scene(nx, mu):
    """The bench block (``nx`` x ``nx`` quads) sliding at ``FRICTION["v0"]`` on the plane
    y = 0 under gravity, its bottom face's contact with Coulomb's ``mu`` (0: frictionless)."""
    import skfem_contact as sc
    from ..model.meshes import bar
    side = BLOCK["side"]
    body = sc.ElasticBody(bar(side, side, nx, nx),
                          sc.Material(E=BLOCK["E"], nu=BLOCK["nu"], rho=BLOCK["rho"]),
                          model="plane_strain", velocity=(FRICTION["v0"], 0.0), name="block")
    plane = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    return sc.Scene([body], contacts=[sc.Contact(body, plane, surface_a="bottom", friction=mu)],
                    gravity=(0.0, -BLOCK["gravity"]))


def bench_friction(nx=16, steps=20, warmup=3):
    """A frictional step against a frictionless one on the same sliding block.

    The block slides throughout the timed steps (``v0 = 2`` m/s, it would stop
    after ``v0 / (mu g)`` = 0.68 s, 600 steps), so every bottom node slips: the
    frictional step solves the Coulomb problem on ``2 (nx + 1)`` stacked normal
    and slip rows (Lemke on the Stewart-Trinkle LCP, ``4 (nx + 1)`` unknowns,
    or the last step's stick and slip states where they still solve it)
    where the frictionless one solves the symmetric LCP of ``nx + 1`` rows by a
    QP, warm-started. Returns the two clocks' summaries and ``ratio``, the
    frictional median step over the frictionless one (the aim is <= 2).
    """
    _whole("nx", nx, minimum=2)
    dt = block_dt()
    fc, pc = time_pair([friction_scene(nx, FRICTION["mu"]), friction_scene(nx, 0.0)], dt, steps, warmup)
    out = dict(nx=nx, dofs=int(fc.stepper.Kstar.shape[0]), contact_rows=nx + 1, dt=dt, steps=steps,
               warmup=warmup, mu=FRICTION["mu"], v0=FRICTION["v0"], **_pair_result(fc, pc))
    out["friction"], out["frictionless"] = out.pop("contact"), out.pop("plain")
    return out


def friction_line(r):
    f, p = r["friction"], r["frictionless"]
    return (f"sliding block, {r['dofs']} DOFs, {r['contact_rows']} contact rows, mu = {r['mu']}: "
            f"frictional {_ms(f['median_step_s'])} ms/step, frictionless {_ms(p['median_step_s'])} "
            f"ms/step, ratio {r['ratio']:.2f} (CPU {r['cpu_ratio']:.2f}; aim <= 2)")


def add_friction_option(p):
    """``--friction`` on the bench parser (see :func:`cmd_bench`)."""
    p.add_argument("--friction", action="store_true",
                   help="instead: a frictional step against a frictionless one on a sliding block")


def cmd_friction(args):
    res = {"friction": bench_friction(steps=args.steps, warmup=args.warmup)}
    print(friction_line(res["friction"]))
    return res


# ------------------------------------------------------------------- 3D block
#: The DOF counts of ``bench --solid`` (``--solid-sizes``; 3e5 only where the factorisation fits).
SOLID_SIZES = (1e4, 1e5)


def solid_n(dofs):
    """Hexahedra per edge of the unit cube with about ``dofs`` DOFs: 3 (n + 1)^3."""
    return max(2, int(round((dofs / 3.0) ** (1.0 / 3.0))) - 1)


def solid_scene(n, contact=True, nz=None):
    """The bench block in 3D: a unit cube of ``n``^3 trilinear hexahedra (:data:`BLOCK`'s
    material, 3D elasticity, floating frame) on the plane z = 0 under gravity, every node of
    its bottom face a check point in contact from t = 0; no Contact if not ``contact``.
    ``nz``: layers of cubic elements (a slab ``nz / n`` high), default ``n``."""
    import numpy as np
    import skfem

    import skfem_contact as sc
    x = np.linspace(0.0, BLOCK["side"], n + 1)
    tol = 1e-9 * BLOCK["side"]
    z = x if nz is None else np.linspace(0.0, BLOCK["side"] * nz / n, nz + 1)
    mesh = skfem.MeshHex.init_tensor(x, x, z).with_boundaries({"bottom": lambda p: p[2] < tol})
    body = sc.ElasticBody(mesh, sc.Material(E=BLOCK["E"], nu=BLOCK["nu"], rho=BLOCK["rho"]),
                          name="block")
    plane = sc.RigidPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0))
    contacts = [sc.Contact(body, plane, surface_a="bottom")] if contact else []
    return sc.Scene([body], contacts=contacts, gravity=(0.0, 0.0, -BLOCK["gravity"]))


#: Above this many DOFs ``bench --solid`` times the contact model, frees it, then times the
#: plain one (each body's quadrature data freed once assembled): both models alive, with
#: their factors and bases, would not fit 24 GB at 3e5 DOFs. The ratio is then of two runs.
SOLID_ALTERNATE_DOFS = 2e5


def bench_solid_size(target, steps=20, warmup=3):
    """Contact and plain step timings of the 3D block with about ``target`` DOFs, with the
    bare back-substitution of the same factorised ``K*``; ``alternating`` says whether the
    two models took turns (a same-run ratio) or ran one after the other
    (:data:`SOLID_ALTERNATE_DOFS`)."""
    n = solid_n(target)
    dt = block_dt()
    head = dict(target_dofs=int(float(target)), n=n, contact_rows=(n + 1) ** 2, dt=dt,
                steps=steps, warmup=warmup)
    if 3 * (n + 1) ** 3 <= SOLID_ALTERNATE_DOFS:
        cc, pc = time_pair([solid_scene(n), solid_scene(n, contact=False)], dt, steps, warmup)
        return dict(head, dofs=int(pc.stepper.Kstar.shape[0]), alternating=True,
                    kstar_nnz=int(cc.stepper.Kstar.nnz), **_pair_result(cc, pc),
                    **time_solves(cc.stepper), **_responses(cc.stepper))
    import gc
    cc = _released_clock(solid_scene(n), dt, steps, warmup)
    kept = dict(dofs=int(cc.stepper.Kstar.shape[0]), kstar_nnz=int(cc.stepper.Kstar.nnz),
                **time_solves(cc.stepper), **_responses(cc.stepper))
    contact = cc.summary()
    del cc                          # the contact model's factors and responses go
    gc.collect()
    plain = _released_clock(solid_scene(n, contact=False), dt, steps, warmup).summary()
    return dict(head, alternating=False, contact=contact, plain=plain,
                ratio=contact["median_step_s"] / plain["median_step_s"],
                cpu_ratio=contact["median_step_cpu_s"] / plain["median_step_cpu_s"], **kept)


def _released_clock(scene, dt, steps, warmup):
    """A :class:`StepClock` of ``scene`` run for ``warmup`` then ``steps`` steps, its bodies'
    quadrature data freed before its first step (``ElasticBody.release_quadrature``); the
    assembly that this forces first counts in the clock's ``prepare_s``, as it does there."""
    import time
    t0 = time.perf_counter()
    for body in scene.bodies:
        body.release_quadrature()
    assembly = time.perf_counter() - t0
    clock = StepClock(scene, dt)
    clock.prepare_s += assembly
    clock.run(warmup, timed=False)
    clock.run(steps)
    return clock


def _responses(stepper):
    """The kept unit-load responses of a run: ``response_solves`` (``K*``, one per DOF the
    rows touch), ``mass_solves`` (``M``, on the first impulse) and ``response_builds`` (the
    times ``W = M* D^T`` was formed; the operators' rigid parts follow ``D_G`` every step)."""
    m = stepper.mmob
    return dict(response_solves=stepper.kmob.solves, mass_solves=m.solves if m else 0,
                response_builds=stepper.kmob.builds)


def solid_table(rows):
    """The 3D block's table: setup, contact and plain ms/step (wall and CPU), the K* solve."""
    heads = [("DOFs", 7), ("rows", 5), ("setup s (contact/plain)", 23), ("contact ms/step (CPU)", 21),
             ("plain ms/step (CPU)", 19), ("ratio (CPU)", 12), ("K* solve ms", 11),
             ("constr. solve ms", 16), ("LCP steps", 9), ("min active", 10),
             ("responses K*/M (builds)", 23)]
    lines = [" | ".join(f"{h:>{w}}" for h, w in heads)]
    lines.append("-" * len(lines[0]))
    for r in rows:
        c, p, n = r["contact"], r["plain"], r["steps"]
        cells = [f"{r['dofs']}" + ("" if r.get("alternating", True) else "*"), f"{r['contact_rows']}", f"{c['setup_s']:.1f} / {p['setup_s']:.1f}",
                 f"{1e3 * c['median_step_s']:.2f} ({1e3 * c['median_step_cpu_s']:.2f})",
                 f"{1e3 * p['median_step_s']:.2f} ({1e3 * p['median_step_cpu_s']:.2f})",
                 f"{r['ratio']:.2f} ({r['cpu_ratio']:.2f})", f"{1e3 * r['kstar_solve_s']:.2f}",
                 f"{1e3 * r['constrained_solve_s']:.2f}", f"{c['lcp_steps']}/{n}",
                 f"{c['active_rows_min']}",
                 f"{r['response_solves']}/{r['mass_solves']} ({r['response_builds']})"]
        lines.append(" | ".join(f"{x:>{w}}" for x, (_, w) in zip(cells, heads)))
    return "\n".join(lines)


def solid_kstar(n):
    """``(K*, System)`` of the 3D block at ``n`` elements per edge and the bench step,
    assembled without factorising anything."""
    from ..dynamics.system import System
    from ..dynamics.timestep import TimeElement
    scene = solid_scene(n)
    system = System(scene, dt=block_dt())
    return TimeElement(dt=block_dt()).kstar(system.K, system.M), system


def _factorisers(n_dofs):
    """``(name, factorise)`` of every K* factorisation on offer: ``factorise(A)`` returns
    ``(solve, bytes kept)``. NATURAL (no reordering) only below 2e4 DOFs: its 3D fill is
    dense."""
    import scipy.sparse.linalg as spla

    def lu(spec, **kw):
        def f(A):
            F = spla.splu(A, permc_spec=spec, **kw)
            return F.solve, 12 * (F.L.nnz + F.U.nnz)
        return f
    out = [("splu MMD_AT_PLUS_A", lu("MMD_AT_PLUS_A")), ("splu COLAMD", lu("COLAMD"))]
    if n_dofs < 2e4:
        out.append(("splu NATURAL", lu("NATURAL")))
    out.append(("splu MMD sym. (dpt=0)", lu("MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                               options=dict(SymmetricMode=True))))
    try:
        import numpy as np
        import pypardiso

        def pardiso(A):
            s = pypardiso.PyPardisoSolver()
            s.set_matrix_type(2)            # real SPD: Cholesky, nested-dissection ordering
            A = A.tocsr()
            from scipy.sparse import triu
            U = triu(A, format="csr")
            s.factorize(U)
            peak = max(s.get_iparm(15), s.get_iparm(16) + s.get_iparm(17)) * 1024

            def solve(b):               # phase 33 alone: PyPardisoSolver.solve compares U first
                s.set_phase(33)
                return s._call_pardiso(U, np.asfortranarray(b))
            return solve, peak
        out.append(("pypardiso (MKL, SPD)", pardiso))
    except ImportError:
        pass
    try:
        from sksparse.cholmod import cholesky

        def cholmod(A):
            F = cholesky(A.tocsc())
            return F, 8 * F.L().nnz
        out.append(("CHOLMOD", cholmod))
    except ImportError:
        pass
    try:
        import pyamg

        def amg(rtol):
            def f(A):
                ml = pyamg.smoothed_aggregation_solver(A.tocsr(), symmetry="symmetric")
                kept = sum(12 * lv.A.nnz for lv in ml.levels)
                return (lambda b: ml.solve(b, tol=rtol, accel="cg", maxiter=500)), kept
            return f
        out += [(f"pyamg SA-CG rtol {r:g}", amg(r)) for r in (1e-8, 1e-12)]
    except ImportError:
        pass
    return out


def bench_factorisations(n, repeats=5, methods=None, stream=None):
    """Factorise the 3D block's ``K*`` (``n`` hexahedra per edge) every way on offer.

    Each row: factorisation s, median solve ms, bytes kept, the relative residual
    ``|K* x - b| / |b|`` and the relative change of ``x`` from the reference, ``splu
    MMD_AT_PLUS_A`` (SuperLU as in 2D; else the first method run), on one random right-hand
    side. Wall and CPU times (CPU above wall: more than one thread).
    ``methods``: names to run (substrings), in that order, default all. Each row is printed
    to ``stream`` (if given) as it is measured.
    """
    import time

    import numpy as np
    A, _ = solid_kstar(n)
    A = A.tocsc()
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    rows, ref = [], None
    offer = _factorisers(A.shape[0])
    if methods:                 # in the order asked for: the first is the reference
        offer = [(name, f) for m in methods for name, f in offer if m in name]
    for name, factorise in offer:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            solve, kept = factorise(A)
        except (RuntimeError, MemoryError) as err:
            rows.append(dict(dofs=A.shape[0], method=name, status=f"failed: {err}"))
            if stream is not None:
                print(f"{name}: failed: {err}", file=stream, flush=True)
            continue
        tf, cf = time.perf_counter() - t0, time.process_time() - c0
        x = solve(b)
        ts, cs = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            x = solve(b)
            ts.append(time.perf_counter() - t0)
            cs.append(time.process_time() - c0)
        if name == "splu MMD_AT_PLUS_A" or ref is None:
            ref = x
        rows.append(dict(dofs=A.shape[0], nnz=int(A.nnz), method=name, status="ok", factor_s=tf,
                         factor_cpu_s=cf, solve_s=_median(ts), solve_cpu_s=_median(cs), kept_bytes=int(kept),
                         residual=float(np.linalg.norm(A @ x - b) / np.linalg.norm(b)),
                         change=float(np.linalg.norm(x - ref) / np.linalg.norm(ref))
                         if ref is not None else float("nan")))
        if stream is not None:
            print(factorisation_table(rows[-1:]).splitlines()[-1], file=stream, flush=True)
        del solve
    return rows


def factorisation_table(rows):
    head = (f"{'DOFs':>7} | {'method':24} | {'factor s (CPU)':>15} | {'solve ms (CPU)':>17} | "
            f"{'MB kept':>8} | {'rel. residual':>13} | change vs ref.")
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"{r['dofs']:7d} | {r['method']:24} | {r['status']}")
            continue
        lines.append(f"{r['dofs']:7d} | {r['method']:24} | "
                     f"{r['factor_s']:6.2f} ({r['factor_cpu_s']:6.2f}) | "
                     f"{1e3 * r['solve_s']:7.2f} ({1e3 * r['solve_cpu_s']:7.2f}) | "
                     f"{r['kept_bytes'] / 2**20:8.1f} | "
                     f"{r['residual']:13.1e} | {r['change']:.1e}")
    return "\n".join(lines)


#: The 3D LCPs of ``bench --solid --lcp``: bottom-face rows of a k x k x 2 slab.
SOLID_LCP_SIZES = (100, 400, 1024, 2025)
#: Lemke is timed up to this many rows (27 s a call at 1089 rows, growing as rows^3).
LEMKE_MAX_ROWS = 1100


def cmd_solid(args):
    """``bench --solid``: the 3D block's step table, then the factorisations and LCPs asked for."""
    thread_warning()
    res = dict(solid=[], factorisations=[], lcp=[])
    sizes = _numbers(args.solid_sizes, float, "--solid-sizes", 8, "DOF counts") \
        if args.solid_sizes.strip() else []
    for target in sizes:
        r = bench_solid_size(target, steps=args.steps, warmup=args.warmup)
        res["solid"].append(r)
        print(f"bench: 3D block at {r['dofs']} DOFs: ratio {r['ratio']:.2f}", flush=True)
    if res["solid"]:
        print(f"\n3D block (unit cube of hexahedra) on a rigid plane under gravity, the bottom "
              f"face in contact; median of {args.steps} steps after {args.warmup} warm-up steps, "
              f"the two models alternating in blocks of {BLOCK_STEPS} (above "
              f"{SOLID_ALTERNATE_DOFS:g} DOFs, *: one after the other, each freed in turn)\n"
              + solid_table(res["solid"]))
    if args.factorisations.strip():
        for target in _numbers(args.factorisations, float, "--factorisations", 8, "DOF counts"):
            res["factorisations"] += bench_factorisations(solid_n(target))
        print("\nK* of the 3D block, factorised every way on offer (one random right-hand side)\n"
              + factorisation_table(res["factorisations"]))
    if args.lcp or args.lcp_only:
        res["lcp"] = bench_lcp(SOLID_LCP_SIZES, capture=capture_solid_lcps)
        print("\nsolve_lcp full-call time on the 3D slab's force LCPs\n" + lcp_table(res["lcp"]))
    return res
