"""The memory estimate of arlequin/model/resources.py against the measured peak resident memory.

    python benchmarks/memory.py            # every shipped deck, a markdown table on stdout
    python benchmarks/memory.py bar_fe     # some decks

Each deck runs as ``arlequin run DECK --set time.end=<short end>`` (the short end times of
tests/regression/shortened.py; field output as shipped) in a fresh process. Its peak resident
memory is ``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` of a small parent process that only
starts it; the baseline is the same for ``python -c "import arlequin.cli, arlequin.app.runner,
arlequin.app.estimate"`` (numpy, scipy, numba, h5py imported, no model). measured = peak -
baseline. Each deck runs once first with ``time.max_steps=1`` so that numba's cache is warm (a
cold cache adds the compiler's memory, tens of MiB, to the first run after a code change).
ratio = estimate / measured: the guard must be within a factor of 2 (0.5 to 2).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.regression.shortened import DECKS, SHORTENED  # noqa: E402

#: what the baseline imports: every module a run imports before its first array
BASELINE = "import arlequin.cli, arlequin.app.runner, arlequin.app.estimate"

_PARENT = ("import resource, subprocess, sys\n"
           "r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)\n"
           "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, r.returncode)\n"
           "sys.stderr.write(r.stderr[-2000:])\n")


def peak_rss(cmd: list[str]) -> int:
    """Peak resident memory (bytes) of ``cmd`` run alone under a parent that does nothing else."""
    env = {**os.environ, "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "2"), "ARLEQUIN_NO_COST": "1"}
    res = subprocess.run([sys.executable, "-c", _PARENT, *cmd], capture_output=True, text=True, env=env,
                         cwd=str(ROOT))
    kib, rc = res.stdout.split()
    if int(rc) != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {rc}: {res.stderr}")
    return int(kib) * 1024  # ru_maxrss is in KiB on Linux


def run_command(stem: str, out: str, extra=()) -> list[str]:
    cmd = [sys.executable, "-m", "arlequin", "run", str(DECKS / f"{stem}.yaml"), "-q", "-o", out]
    for ov in [*SHORTENED[stem], *extra]:
        cmd += ["--set", ov]
    return cmd


def measure(stem: str, baseline: int, tmp: str) -> dict:
    """Estimate and measured peak (bytes) of one shortened deck."""
    from arlequin.deck import load_deck
    from arlequin.model import resources

    est = resources.estimate(load_deck(DECKS / f"{stem}.yaml", SHORTENED[stem]))
    peak_rss(run_command(stem, f"{tmp}/{stem}_warm", ["time.max_steps=1"]))
    t0 = time.perf_counter()
    peak = peak_rss(run_command(stem, f"{tmp}/{stem}"))
    measured = peak - baseline
    return {"deck": stem, "estimate": est, "peak": peak, "measured": measured,
            "ratio": est.total / measured, "wall": time.perf_counter() - t0}


def table(results: list[dict], baseline: int) -> str:
    from arlequin.model import resources

    mib = 2.0**20
    lines = [
        "| deck | short end | counts | estimate (MiB) | of which runtime | measured peak - baseline (MiB) | "
        "estimate / measured | wall (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        est = r["estimate"]
        counts = "; ".join(f"{row.name}: " + ", ".join(f"{v} {k}" for k, v in row.counts.items())
                           for row in est.rows if row.kind in ("fe", "sph", "coupling"))
        runtime = sum(row.bytes for row in est.rows if row.kind == "runtime")
        lines.append(f"| {r['deck']} | {SHORTENED[r['deck']][0].split('=')[1]} s | {counts} | "
                     f"{est.total / mib:.1f} | {runtime / mib:.0f} | {r['measured'] / mib:.1f} | "
                     f"{r['ratio']:.2f} | {r['wall']:.1f} |")
    ok = all(0.5 <= r["ratio"] <= 2.0 for r in results)
    lines.append("")
    lines.append(f"Baseline (`python -c \"{BASELINE}\"`): {baseline / mib:.1f} MiB. "
                 f"Every ratio within [0.5, 2]: {'yes' if ok else 'NO'}. "
                 f"Runtime term: resources.RUNTIME_BYTES = {resources.size(resources.RUNTIME_BYTES)} plus "
                 + ", ".join(f"{k} {resources.size(v)}" for k, v in resources.RUNTIME_KIND_BYTES.items())
                 + f"; {os.environ.get('NUMBA_NUM_THREADS', '2')} numba threads.")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    stems = argv or sorted(SHORTENED)
    baseline = peak_rss([sys.executable, "-c", BASELINE])
    with tempfile.TemporaryDirectory() as tmp:
        results = []
        for stem in stems:
            results.append(measure(stem, baseline, tmp))
            print(f"{stem}: ratio {results[-1]['ratio']:.2f}", file=sys.stderr)
    print(table(results, baseline))
    return 0 if all(0.5 <= r["ratio"] <= 2.0 for r in results) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
