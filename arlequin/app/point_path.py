"""Reading and checking the path table of ``arlequin point`` (PATH.csv), and its error type.

Split from :mod:`arlequin.app.point` (the driver) so that the input contract, every check a
path must pass before anything is integrated, reads on its own. The path is a CSV table: a
column ``time`` (s) and, for each of the six components 11 22 33 12 23 13, either ``E<ij>``
(Green-Lagrange strain prescribed) or ``S<ij>`` (second Piola-Kirchhoff stress prescribed, Pa),
linear in time between rows; a component in neither column has zero strain. Tensor components
throughout (E12 is half the engineering shear).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Components in column order; (i, j) of each in the 3x3 tensor.
COMPONENTS = ("11", "22", "33", "12", "23", "13")
_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))
EXIT_INPUT, EXIT_NO_SOLUTION = 2, 3


class PointError(Exception):
    """A bad path, material or option (``exit_code`` 2), or a path the material cannot follow
    (no strain gives the prescribed stress, no step meets the tolerance: ``exit_code`` 3)."""

    def __init__(self, message: str, exit_code: int = EXIT_INPUT):
        super().__init__(message)
        self.exit_code = exit_code


@dataclass(frozen=True)
class LoadPath:
    """A validated path.

    Attributes
    ----------
    time : (n,) float64
        Row times (s), strictly increasing, n >= 2.
    values : (n, 6) float64
        Per row and component (order :data:`COMPONENTS`): the prescribed strain (-) or stress
        (Pa); 0 for a component not in the table (zero strain).
    stress_controlled : (6,) bool
        True where the component's stress is prescribed (``S<ij>``), False for strain.
    source : str
        Where the path was read from, for messages.
    """

    time: np.ndarray
    values: np.ndarray
    stress_controlled: np.ndarray
    source: str = "path"



def parse_path(lines, source: str = "path") -> LoadPath:
    """Validate a path table given as CSV text lines (header first; blank lines and lines
    starting with ``#`` are skipped). Raises :class:`PointError` on any problem."""
    rows = [r for r in csv.reader(ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#"))]
    if not rows:
        raise PointError(f"{source}: empty, expected a header row (time, E11 or S11, ...)")
    header = [h.strip() for h in rows[0]]
    allowed = ["time"] + [f"{k}{c}" for c in COMPONENTS for k in "ES"]
    unknown = [h for h in header if h not in allowed]
    if unknown:
        raise PointError(f"{source}: unknown column {', '.join(repr(h) for h in unknown)} "
                         f"(columns are time and, per component, E or S followed by one of "
                         f"{' '.join(COMPONENTS)})")  # fmt: skip
    seen = {}
    for h in header:
        key = "time" if h == "time" else h[1:]
        if key in seen:
            what = "column time" if key == "time" else f"component {key}"
            raise PointError(f"{source}: {what} given twice ({seen[key]} and {h})")
        seen[key] = h
    if "time" not in seen:
        raise PointError(f"{source}: no time column (header: {', '.join(header)})")
    data = []
    for n, r in enumerate(rows[1:], start=1):
        if len(r) != len(header):
            raise PointError(f"{source}: data row {n} has {len(r)} values, the header {len(header)}")
        try:
            vals = [float(x) for x in r]
        except ValueError:
            raise PointError(f"{source}: data row {n}: not a number in {r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise PointError(f"{source}: data row {n}: not finite: {r}")
        data.append(vals)
    if len(data) < 2:
        raise PointError(f"{source}: {len(data)} data row(s), a path needs at least 2")
    table = np.array(data, dtype=np.float64)
    t = table[:, header.index("time")]
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        i = int(bad[0])
        raise PointError(f"{source}: time not increasing: data row {i + 2} (t = {float(t[i + 1])!r}) "
                         f"after data row {i + 1} (t = {float(t[i])!r})")  # fmt: skip
    values = np.zeros((len(t), 6))
    stress = np.zeros(6, dtype=bool)
    for k, c in enumerate(COMPONENTS):
        name = seen.get(c)
        if name is not None:
            values[:, k] = table[:, header.index(name)]
            stress[k] = name[0] == "S"
    for n in range(len(t)):  # C = I + 2E must be positive definite (its diagonal, if mixed)
        lowest = (np.linalg.eigvalsh(_tensor(values[n])).min() if not stress.any()
                  else min([values[n, k] for k in range(3) if not stress[k]], default=0.0))  # fmt: skip
        if lowest <= -0.5:
            raise PointError(f"{source}: data row {n + 1}: I + 2E is not positive definite (no stretch)")
    return LoadPath(time=t, values=values, stress_controlled=stress, source=source)


def read_path(path) -> LoadPath:
    """Read and validate the path CSV file ``path`` (see :func:`parse_path`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PointError(f"{path}: cannot read the path ({getattr(exc, 'strerror', None) or exc})") from None
    return parse_path(text.splitlines(), str(path))


def _tensor(v6) -> np.ndarray:
    T = np.zeros((3, 3))
    for k, (i, j) in enumerate(_INDEX):
        T[i, j] = T[j, i] = v6[k]
    return T
