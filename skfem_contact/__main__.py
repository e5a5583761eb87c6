"""Command line: ``python -m skfem_contact paper [--out DIR]``."""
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
        plot_contact_force([results[k] for k in pick], labels,
                           exact=lambda t: np.where((t > 0) & (t < T), F, 0.0), ax=ax)
        ax.set_xlim(0, 70)
        ax.set_title("Two bars in longitudinal impact (Huh & Kwak 1991, Fig. 4)")
        fig.tight_layout()
        fig.savefig(os.path.join(out, "bar_impact.png"), dpi=120)
        plt.close(fig)
    return rows


def cmd_paper(args):
    out = args.out
    if out:
        os.makedirs(out, exist_ok=True)
    summary = {"bar_impact": paper_bars(out)}
    if out:
        with open(os.path.join(out, "summary.json"), "w") as fh:
            json.dump(summary, fh, indent=2, default=float)
        print(f"wrote {out}/summary.json and {out}/bar_impact.png")
    return summary


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m skfem_contact",
                                     description="Huh & Kwak (1991) dynamic contact for scikit-fem")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("paper", help="reproduce the paper's examples (Fig. 4)")
    p.add_argument("--out", default="paper_out", help="output folder (default: paper_out)")
    p.set_defaults(func=cmd_paper)
    args = parser.parse_args(argv)
    args.func(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
