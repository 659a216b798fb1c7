"""The whole explicit step of a deck timed through ``arlequin run`` (a fresh process per run).

Used by benchmarks/fe_kernel.py and benchmarks/sph_kernel.py for their whole-step rows: the
loop time of the run (build excluded) per step and per element or particle, from summary.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def whole_step(deck: str, threads: int, runs: int, per: str, overrides=()) -> tuple[float, float, float, dict]:
    """(median, min, max) microseconds per ``per`` ("elements" | "particles") and step, and the
    last run's phases (s per step), over ``runs`` runs of ``deck`` with ``threads`` numba threads."""
    times, phases = [], {}
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    for _ in range(runs + 1):  # run 0 loads the numba cache
        with tempfile.TemporaryDirectory() as out:
            sets = [a for o in overrides for a in ("--set", o)]
            subprocess.run([sys.executable, "-m", "arlequin", "run", str(HERE / "decks" / deck), "-o", out, "-q", *sets],
                           check=True, env=env, stdout=subprocess.DEVNULL)
            s = json.loads((Path(out) / "summary.json").read_text())
        steps = s["steps"]
        times.append(s["loop_time"] / (steps * s["sizes"][per]) * 1e6)
        phases = {k: v / steps for k, v in s["wall_time_phases"].items() if k != "build"}
    t = np.array(times[1:])
    return float(np.median(t)), float(t.min()), float(t.max()), phases
