"""The commands of ``python -m skfem_contact``: ``paper``, ``study``, ``bench``."""
import argparse
import json
import os
import sys


def _table(rows, cols):
    head = " | ".join(f"{c:>{w}}" for c, w, _ in cols)
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(" | ".join(f"{fmt(r[c]):>{w}}" for c, w, fmt in cols))
    return "\n".join(lines)


def paper_bars(out):
    """Fig. 4: the two-bar impact on the paper's coarse mesh and on refined meshes."""
    import numpy as np
    from . import paper
    runs = [dict(n1=4, dt=2e-6, beta=0.25), dict(n1=4, dt=2e-6),
            dict(n1=32), dict(n1=64), dict(n1=128),
            dict(n1=16, dt=1e-6), dict(n1=128, dt=1e-6)]
    results, rows = [], []
    for r in runs:
        res, row = paper.run_bars(r["n1"], dt=r.get("dt"), beta=r.get("beta", 0.5))
        row["mesh"] = ("paper: " if r.get("beta") == 0.25 else "") + row["mesh"]
        results.append(res)
        rows.append(row)
    f = lambda x: f"{x:.4g}"
    pct = lambda x: f"{100 * x:.2f}%"
    print("Two bars in longitudinal impact (paper Fig. 4); exact force "
          f"{rows[0]['exact_force']:.2f} N for {rows[0]['exact_duration'] * 1e6:.2f} us")
    print(_table(rows, [("mesh", 22, str), ("dt", 7, lambda x: f"{x * 1e6:.3g}us"),
                        ("cfl", 5, lambda x: f"{x:.2f}"), ("beta", 4, str), ("plateau_force", 13, f), ("peak_force", 10, f),
                        ("duration", 10, lambda x: f"{x * 1e6:.2f}us"),
                        ("force_rms_error", 15, pct), ("energy_ratio", 12, lambda x: f"{x:.4f}"),
                        ("qp_lemke_max_diff", 17, lambda x: f"{x:.1e}")]))
    if out:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from .plots import plot_contact_force
        F, T = paper.bar_reference()
        fig, ax = plt.subplots(figsize=(8, 4.5))
        pick = [0, 2, 6]
        labels = [f"{rows[k]['mesh']}, dt={rows[k]['dt'] * 1e6:.3g} us, beta={rows[k]['beta']}"
                  for k in pick]
        plot_contact_force([results[k] for k in pick], labels=labels, time_unit=1e-6,
                           exact=lambda t: np.where((t > 0) & (t < T), F, 0.0), ax=ax)
        ax.set_xlim(0, 70)
        ax.set_title("Two bars in longitudinal impact (Huh & Kwak 1991, Fig. 4)")
        fig.tight_layout()
        fig.savefig(os.path.join(out, "bar_impact.png"), dpi=120)
        plt.close(fig)
    return rows


def paper_sphere(out, refinements=(0.06, 0.03, 0.015)):
    """Table 1 and Fig. 6: the sphere on a rigid plane against Hertz."""
    from ..model import meshes
    from . import paper
    conv = refinements[1]
    mesh_paper = meshes.half_disk_paper(paper.SPHERE["R"])
    graded = {h: meshes.half_disk(paper.SPHERE["R"], h_contact=h) for h in refinements}
    rows, curves = [], {}
    for v0 in sorted(paper.TABLE1):
        hs = refinements if v0 == 3.0 else (conv,)
        res, row = paper.run_sphere(mesh_paper, v0, "paper")
        rows.append(row)
        for h in hs:
            res, row = paper.run_sphere(graded[h], v0, f"graded h={h:g}")
            row["h_contact"] = h
            rows.append(row)
            if h == conv:
                curves[v0] = res
    _print_table1(rows, conv)
    if out:
        _plot_fig6(curves, os.path.join(out, "sphere_impact.png"))
    return rows


def _print_table1(rows, conv):
    print("\nElastic sphere on a rigid plane (paper Table 1). Peak force: moving average over "
          "T/40 (pointwise peak in brackets); duration: force above 1e-3 of the peak.")
    cols = "v0 | Hertz F | paper F | ours, paper mesh | ours, converged | Hertz T | paper T | ours, paper mesh | ours, converged"
    print(cols + "\n" + "-" * len(cols))
    for v0 in sorted({r["v0"] for r in rows}):
        p = next(r for r in rows if r["v0"] == v0 and r["mesh"] == "paper")
        c = next(r for r in rows if r["v0"] == v0 and r.get("h_contact") == conv)
        print(f"{v0:3g} | {c['hertz_max_force']:7.2f} | {c['paper_max_force']:7.2f} | "
              f"{p['max_force']:7.2f} [{p['max_force_pointwise']:.2f}] | "
              f"{c['max_force']:7.2f} [{c['max_force_pointwise']:.2f}] | {c['hertz_duration']:.3f} | "
              f"{c['paper_duration']:.3f} | {p['duration']:.3f} | {c['duration']:.3f}")
    print("\nConvergence and distance to Hertz (graded half-disks, nodes on the true sphere):")
    for r in rows:
        if "h_contact" in r:
            print(f"  v0={r['v0']:3g} h_contact={r['h_contact']:<6g} {r['elements']:5d} elements, dt={r['dt']:g}: "
                  f"F={r['max_force']:.3f} ({100 * (r['max_force'] / r['hertz_max_force'] - 1):+.1f}% vs Hertz), "
                  f"T={r['duration']:.4f} ({100 * (r['duration'] / r['hertz_duration'] - 1):+.1f}%), "
                  f"QP-Lemke {r['qp_lemke_max_diff']:.1e}")


def _plot_fig6(curves, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from . import paper
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for v0, res in curves.items():
        ax = axes[1] if v0 == 3.0 else axes[0]
        line, = ax.plot(res.force_time, res.contact_force[:, 0], lw=1.2, label=f"v0={v0:g}, FE")
        t = np.linspace(0.0, res.t[-1], 800)
        ax.plot(t, paper.hertz_history(v0, t), "--", color=line.get_color(), label=f"v0={v0:g}, Hertz")
    for ax in axes:
        ax.set_xlabel("time")
        ax.set_ylabel("contact force")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Elastic sphere on a rigid plane (Huh & Kwak 1991, Fig. 6)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cmd_paper(args):
    out = args.out
    if out:
        os.makedirs(out, exist_ok=True)
    summary = {"bar_impact": paper_bars(out), "sphere_impact": paper_sphere(out)}
    if out:
        with open(os.path.join(out, "summary.json"), "w") as fh:
            json.dump(summary, fh, indent=2, default=float)
        print(f"wrote {out}/summary.json, {out}/bar_impact.png and {out}/sphere_impact.png")
    return summary


def pin_threads(argv):
    """Re-run a timing command with ``OMP_NUM_THREADS=1`` if it was not set.

    The one place the package sets a process-wide variable, and only for the
    ``bench`` and ``study`` commands run as ``python -m skfem_contact``: numpy
    (and its BLAS) is loaded with the package before this module runs, so the
    variable only takes effect in a fresh process, hence the re-exec. On 2 cores
    threaded BLAS doubled the step times. Importing any module sets nothing.
    """
    if argv[:1] in (["bench"], ["study"]) and os.environ.get("OMP_NUM_THREADS") != "1":
        os.environ["OMP_NUM_THREADS"] = "1"
        os.execv(sys.executable, [sys.executable, "-m", "skfem_contact", *argv])


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog="python -m skfem_contact",
                                     description="Huh & Kwak (1991) dynamic contact for scikit-fem")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("paper", help="reproduce the paper's examples (Fig. 4, Table 1, Fig. 6)")
    p.add_argument("--out", default="paper_out", help="output folder (default: paper_out)")
    p.set_defaults(func=cmd_paper)
    from . import bench, study
    study.register(sub)
    bench.register(sub)
    args = parser.parse_args(argv)
    args.func(args)
    return 0
