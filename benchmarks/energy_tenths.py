"""Energy error of a finished run by tenths of the run: does it drift or stay bounded?

    arlequin run decks/beam_fe.yaml --set time.end=21e-3 --set output.fields=null -o /tmp/beam30 -q
    python benchmarks/energy_tenths.py /tmp/beam30/energy.csv

Prints, for each tenth of energy.csv's rows, the largest and the mean of
|total(t) - total(0)| / max kinetic energy.
"""

from __future__ import annotations

import sys

import numpy as np


def main(path: str) -> None:
    d = np.genfromtxt(path, delimiter=",", names=True)
    t, total, kinetic = d["time"], d["total"], d["kinetic"]
    err = np.abs(total - total[0]) / kinetic.max()
    n = t.size
    print("| tenth | t (ms) | max error / peak kinetic | mean |")
    print("|---|---|---|---|")
    for i in range(10):
        s = slice(i * n // 10, (i + 1) * n // 10)
        print(f"| {i + 1} | {t[s][0] * 1e3:.2f}–{t[s][-1] * 1e3:.2f} | {err[s].max():.3e} | {err[s].mean():.3e} |")


if __name__ == "__main__":
    main(sys.argv[1])
