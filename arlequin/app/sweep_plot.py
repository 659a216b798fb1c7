"""Plots of sweeps: error against wall time (a speed-accuracy front) and one panel per varied
key (``sweep.png``). matplotlib is optional: without it nothing is drawn."""

from __future__ import annotations

import math
from pathlib import Path


def plot_series(series: dict, path, title: str = "", xlabel: str = "wall time (s)",
                ylabel: str = "largest relative error against the reference (%)") -> Path | None:
    """Log-log plot of error (fraction, drawn in %) against cost, one line per series.

    ``series``: ``{label: [(cost, error, point_label), ...]}``; points without a finite
    positive cost or a finite error are left out. Returns the path, or None if nothing to draw.
    """
    clean = {}
    for name, pts in series.items():
        p = [(x, max(abs(y), 1e-12), lab) for x, y, lab in pts
             if isinstance(x, (int, float)) and isinstance(y, (int, float))
             and math.isfinite(x) and x > 0 and math.isfinite(y)]
        if p:
            clean[name] = sorted(p)
    if not clean:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.6), dpi=120)
    for name, pts in clean.items():
        xs = [p[0] for p in pts]
        ys = [100 * p[1] for p in pts]
        ax.plot(xs, ys, "o-", label=name)
        for x, y, lab in zip(xs, ys, [p[2] for p in pts]):
            if lab:
                ax.annotate(lab, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    for axis, values in ((ax.xaxis, [p[0] for v in clean.values() for p in v]),
                         (ax.yaxis, [100 * p[1] for v in clean.values() for p in v])):
        lo, hi = min(values), max(values)
        mid = math.sqrt(lo * hi)
        span = max(hi / lo, 3.0) ** 0.5 * 1.15  # at least a factor 3: a 1-2-5 tick falls inside
        (ax.set_xlim if axis is ax.xaxis else ax.set_ylim)(mid / span, mid * span)
        axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    if len(clean) > 1 or next(iter(clean)):
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def plot_sweep(rows: list[dict], keys: list[str], path, title: str = "") -> Path | None:
    """``sweep.png``: error against wall time; runs that differ in the first varied key only
    are joined by a line (one line per combination of the other keys)."""
    series: dict = {}
    for r in rows:
        if r.get("status") != "finished":
            continue
        group = ", ".join(f"{k.split('.')[-1]}={r.get(k)}" for k in keys[1:])
        lab = f"{keys[0].split('.')[-1]}={r.get(keys[0])}" if keys else ""
        series.setdefault(group, []).append((r.get("wall_time"), r.get("error"), lab))
    skipped = sum(1 for r in rows if r.get("status") != "finished" or not isinstance(r.get("error"), float))
    note = f" ({skipped} run(s) without a reference error not drawn)" if skipped else ""
    return plot_series(series, path, title=f"speed-accuracy trade: {title}{note}")
