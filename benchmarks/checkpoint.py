"""What ``output.checkpoint.every`` costs: wall time per checkpoint, its size, and the loop time
of a run with and without checkpoints (shipped decks, shortened, no field frames).

    python benchmarks/checkpoint.py                 # bar_fe, bar_sph, bar_mixed, beam_fe
    python benchmarks/checkpoint.py bar_mixed       # one deck

Each checkpoint is timed where the run writes it (state gathered, tables flushed and fsync'ed,
npz written, fsync'ed and renamed); the loop times are the best of ``REPEATS`` runs each way.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

DECKS = Path(__file__).resolve().parent.parent / "decks"
#: deck -> (time.end (s), checkpoints per run)
CASES = {"bar_fe": (20e-6, 10), "bar_sph": (2e-6, 4), "bar_mixed": (4e-6, 5), "beam_fe": (40e-6, 10)}
REPEATS = 2


def measure(stem: str) -> dict:
    from arlequin.app import runner
    from arlequin.deck import load_deck

    end, count = CASES[stem]
    spent: list[float] = []
    sizes: list[int] = []
    write = runner.write_checkpoint

    def timed(out_dir, arrays, meta):
        t0 = time.perf_counter()
        path = write(out_dir, arrays, meta)
        spent.append(time.perf_counter() - t0)
        sizes.append(path.stat().st_size)
        return path

    runner.write_checkpoint = timed
    try:
        loops = {}
        for label, extra in (("none", []), ("every", [f"output.checkpoint.every={end / count!r}"])):
            best = float("inf")
            for _ in range(REPEATS):
                deck = load_deck(DECKS / f"{stem}.yaml", [f"time.end={end!r}", "output.fields=null", *extra])
                with tempfile.TemporaryDirectory() as tmp:
                    s = runner.run_deck(deck, Path(tmp) / "run", quiet=True)
                best = min(best, s["loop_time"])
            loops[label] = best
        steps = s["steps"]
    finally:
        runner.write_checkpoint = write
    n = len(spent) // REPEATS
    return {"deck": stem, "steps": steps, "checkpoints": n, "mb": sizes[-1] / 2**20,
            "ms": 1e3 * min(spent), "loop_none": loops["none"], "loop_every": loops["every"]}


def main(stems: list[str]) -> None:
    print("| deck (shortened) | steps | checkpoints | size (MB) | ms per checkpoint | loop without (s) "
          "| loop with (s) | ms per step |")
    print("|---|---|---|---|---|---|---|---|")
    for stem in stems:
        r = measure(stem)
        per_step = 1e3 * r["loop_none"] / r["steps"]
        print(f"| {r['deck']} | {r['steps']} | {r['checkpoints']} | {r['mb']:.2f} | {r['ms']:.1f} | "
              f"{r['loop_none']:.2f} | {r['loop_every']:.2f} | {per_step:.2f} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or list(CASES))
