"""Long runs: bar_mixed and the beam for 10 x their end time, stable, no energy drift, flat memory.

    python benchmarks/long_runs.py                 # bar_mixed and beam_fe (about 10 min on 2 cores)
    python benchmarks/long_runs.py --beam mixed    # beam_mixed instead (about 40 min)
    python benchmarks/long_runs.py --factor 3      # 3 x the end time (a quicker look)

Prints a markdown table for benchmarks/stability.md. Each deck runs as ``arlequin run DECK -q
--set time.end=<factor x end> --set output.fields=null`` in its own process (energy rows every
step, as the decks ask). While it runs, its resident memory (VmRSS of /proc/<pid>/status) is
sampled every ``--every`` seconds together with the step it has reached (the rows of energy.csv).

Columns
-------
* stable: the run finished (no diagnosis) and max |E(t) - E(0)| < 1e-3 of the peak kinetic
  energy (the test suite's bound on the energy balance).
* energy error: max |E(t) - E(0)| / peak kinetic over the run; its least-squares line in time,
  |err|(t) = a + b t, gives the drift b T over the run (T = its end), in the same unit. No drift:
  b T is below the spread of |err| (its standard deviation), and the largest error of the last
  tenth of the run is not above that of the first tenth times ``DRIFT_RATIO``.
* memory: RSS after the build (first sample past a tenth of the steps), at the end, and the slope
  of RSS against the step count (least squares over those samples), in KiB per 1000
  steps, next to what the probe history adds per step (the recorder keeps every probe sample in
  memory for the extrema: an output, arlequin/model/resources.py SAMPLE + SAMPLE_PROBE per probe).
  "flat" = the slope beyond the probe history is below ``FLAT_KIB_PER_1000`` KiB per 1000 steps.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

DECKS = ROOT / "decks"
#: |err| at the end of the run may not exceed the start's by more than this factor
DRIFT_RATIO = 2.0
#: memory slope beyond the probe history that still counts as flat (KiB per 1000 steps)
FLAT_KIB_PER_1000 = 4.0


def _rss(pid: int) -> int | None:
    """VmRSS (bytes) of process ``pid``, or None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


class _Rows:
    """Counts the rows of a growing CSV file without reading it again from the start."""

    def __init__(self, path: Path):
        self.path, self.offset, self.rows = path, 0, -1  # the header is not a row

    def count(self) -> int:
        try:
            with open(self.path, "rb") as fh:
                fh.seek(self.offset)
                chunk = fh.read()
        except OSError:
            return 0
        self.offset += len(chunk)
        self.rows += chunk.count(b"\n")
        return max(self.rows, 0)


def run_long(stem: str, factor: float, every: float, out: Path) -> dict:
    """Run deck ``stem`` for ``factor`` x its end time; sample memory; return the figures."""
    from arlequin.deck import load_deck
    from arlequin.model import resources

    base = load_deck(DECKS / f"{stem}.yaml")
    end = factor * float(base.time.end)
    overrides = [f"time.end={end!r}", "output.fields=null"]
    cmd = [sys.executable, "-m", "arlequin", "run", str(DECKS / f"{stem}.yaml"), "-q", "-o", str(out)]
    for ov in overrides:
        cmd += ["--set", ov]
    env = {**os.environ, "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "2")}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                            cwd=str(ROOT))
    energy = _Rows(out / "energy.csv")
    samples = []  # (seconds, step, rss bytes)
    while proc.poll() is None:
        rss = _rss(proc.pid)
        if rss is not None:
            samples.append((time.perf_counter() - t0, energy.count(), rss))
        time.sleep(every)
    err_text = proc.stderr.read() if proc.stderr else ""
    wall = time.perf_counter() - t0
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "energy.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["time"]) for r in rows])
    total = np.array([float(r["total"]) for r in rows])
    peak = max(float(summary["energy"]["peak_kinetic"]), 1e-300)
    err = np.abs(total - total[0]) / peak
    a, b = (np.polyfit(t, err, 1)[::-1] if t.size > 2 else (0.0, 0.0))
    tenth = max(1, t.size // 10)
    first, last = float(err[:tenth].max()), float(err[-tenth:].max())
    n_probes = len(base.output.probes)
    history = resources.SAMPLE + resources.SAMPLE_PROBE * n_probes  # bytes per sampled step
    # after the build: the samples past the first tenth of the steps (the build's temporaries,
    # freed before the loop, do not enter the slope)
    done = max((s for _, s, _ in samples), default=0)
    stepped = [(s, r) for _, s, r in samples if s > 0 and s >= 0.1 * done]
    if len(stepped) > 2:
        steps = np.array([s for s, _ in stepped], dtype=float)
        rss = np.array([r for _, r in stepped], dtype=float)
        slope = float(np.polyfit(steps, rss, 1)[0])  # bytes per step
        rss_start, rss_end = rss[0], rss[-1]
    else:
        slope, rss_start, rss_end = float("nan"), float("nan"), float("nan")
    finished = bool(summary.get("finished"))
    max_err = float(err.max()) if err.size else float("nan")
    return {
        "deck": stem, "end": end, "steps": summary.get("steps_taken", summary.get("steps")), "wall": wall,
        "finished": finished, "diagnosis": summary.get("error") or (err_text.strip().splitlines() or [""])[-1],
        "stable": finished and max_err < 1e-3, "max_err": max_err, "drift": float(b) * end,
        "spread": float(err.std()), "first": first, "last": last,
        "no_drift": float(b) * end <= max(float(err.std()), 1e-300) and last <= DRIFT_RATIO * max(first, 1e-300),
        "rss_start": rss_start, "rss_end": rss_end, "rss_max": max((r for *_, r in samples), default=float("nan")),
        "slope_kib_1000": slope * 1000 / 1024, "history_kib_1000": history * 1000 / 1024,
        "flat": slope * 1000 / 1024 - history * 1000 / 1024 < FLAT_KIB_PER_1000,
        "samples": len(samples),
    }


def table(results: list[dict], factor: float, every: float) -> str:
    mib = 2.0**20
    lines = [
        f"## Long runs: {factor:g} x the end time (`python benchmarks/long_runs.py`)",
        "",
        "| deck | end | steps | wall (s) | stable | max energy error / peak kinetic | drift b T | spread | "
        "first / last tenth | no drift | RSS after build (MiB) | RSS end (MiB) | RSS slope (KiB / 1000 steps) | "
        "probe history (KiB / 1000 steps) | memory flat |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['deck']} | {r['end'] * 1e6:.0f} us | {r['steps']} | {r['wall']:.0f} | "
            f"{'yes' if r['stable'] else 'NO: ' + str(r['diagnosis'])} | {r['max_err']:.2e} | {r['drift']:+.2e} | "
            f"{r['spread']:.2e} | {r['first']:.2e} / {r['last']:.2e} | {'yes' if r['no_drift'] else 'NO'} | "
            f"{r['rss_start'] / mib:.1f} | {r['rss_end'] / mib:.1f} | {r['slope_kib_1000']:.2f} | "
            f"{r['history_kib_1000']:.2f} | {'yes' if r['flat'] else 'NO'} |")
    lines += ["", f"Definitions in benchmarks/long_runs.py; memory sampled every {every:g} s "
                  f"({', '.join(str(r['samples']) for r in results)} samples); "
                  f"{os.environ.get('NUMBA_NUM_THREADS', '2')} numba thread(s); {time.strftime('%Y-%m-%d')}."]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--beam", choices=("fe", "mixed"), default="fe", help="beam_fe.yaml or beam_mixed.yaml")
    ap.add_argument("--factor", type=float, default=10.0, help="end time multiple (default 10)")
    ap.add_argument("--every", type=float, default=1.0, help="seconds between memory samples")
    args = ap.parse_args(argv)
    stems = ["bar_mixed", f"beam_{args.beam}"]
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for stem in stems:
            r = run_long(stem, args.factor, args.every, Path(tmp) / stem)
            print(f"{stem}: {r['steps']} steps in {r['wall']:.0f} s, stable {r['stable']}", file=sys.stderr)
            results.append(r)
    print(table(results, args.factor, args.every))
    return 0 if all(r["stable"] and r["no_drift"] and r["flat"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
