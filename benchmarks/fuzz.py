"""Fuzz the deck layer: ``arlequin validate`` on many mutated and generated decks.

Runs ``--cases`` decks from the strategies of tests/unit/test_deck_fuzz.py (mutated shipped
decks, decks generated from the schema) through ``arlequin validate --no-estimate`` in-process,
and prints the number of cases, of crashes (an exit status other than 0 or 2, an exception, or a
traceback in the output), the exit statuses and the wall time. Each crash's deck is written to
``--out`` (default /tmp/arlequin_fuzz_crashes) with its error. Exit status 1 when any crashed.

    python benchmarks/fuzz.py --cases 10000
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

from tests.unit.test_deck_fuzz import any_deck, validate_bytes  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--out", default=str(Path(tempfile.gettempdir()) / "arlequin_fuzz_crashes"))
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(prefix="arlequin_fuzz_"))
    codes: collections.Counter = collections.Counter()
    crashes: list[tuple[bytes, str]] = []
    slowest = [0.0, b""]

    @seed(args.seed)
    @settings(max_examples=args.cases, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(any_deck())
    def case(data):
        t0 = time.perf_counter()
        outcome = validate_bytes(data, folder)
        dt = time.perf_counter() - t0
        if dt > slowest[0]:
            slowest[:] = [dt, data]
        codes[outcome.exit_code] += 1
        if outcome.crash is not None:
            crashes.append((data, outcome.crash))
            (out / f"crash_{len(crashes)}.yaml").write_bytes(data)
            (out / f"crash_{len(crashes)}.txt").write_text(outcome.crash)

    t0 = time.perf_counter()
    case()
    wall = time.perf_counter() - t0
    n = sum(codes.values())
    load = os.getloadavg()
    print(f"cases: {n}")
    print(f"crashes: {len(crashes)}")
    print("exit statuses: " + ", ".join(f"{k}: {v}" for k, v in sorted(codes.items(), key=str)))
    print(f"wall time: {wall:.1f} s ({1e3 * wall / max(n, 1):.1f} ms per case), slowest case {slowest[0]:.2f} s")
    print(f"load average: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    (out / "slowest.yaml").write_bytes(slowest[1])
    print(f"slowest deck: {out / 'slowest.yaml'}")
    if crashes:
        print(f"crash decks and errors: {out}")
        print(crashes[0][1][-1500:])
    return 1 if crashes else 0


if __name__ == "__main__":
    sys.exit(main())
