"""A run's figures against its deck's ``reference:`` section (DECK.md, ``arlequin check``).

Each reference extremum ``(time, value)`` of a probe is paired with the run's extremum of the
same rank n; the relative errors are

    err_time = (t_run - t_ref) / t_ref,   err_value = (v_run - v_ref) / |v_ref|,

and the row is ``ok`` when |err_time| <= rtol_time and |err_value| <= rtol_value. A reference
extremum the run did not produce is a miss with NaN errors. The crater reference
(``reference.crater``) is compared by :func:`arlequin.analysis.crater.compare_crater`.
No I/O; the command line and the sweep table print these rows.
"""

from __future__ import annotations

import numpy as np

from arlequin.analysis.crater import compare_crater


def compare_reference(deck, extrema_rows: list[dict]) -> list[dict]:
    """Rows comparing each reference extremum with the run's; ``ok`` False for a miss."""
    rows = []
    ref = deck.reference
    if ref is None or ref.extrema is None:
        return rows
    for probe, entries in ref.extrema.items():
        got = [r for r in extrema_rows if r["probe"] == probe]
        for i, entry in enumerate(entries):
            row = {"probe": probe, "n": i + 1, "ref_time": entry.time, "ref_value": entry.value}
            if i < len(got):
                dt_rel = (got[i]["time"] - entry.time) / entry.time
                dv_rel = (got[i]["value"] - entry.value) / abs(entry.value)
                row.update(time=got[i]["time"], value=got[i]["value"], err_time=dt_rel, err_value=dv_rel,
                           ok=abs(dt_rel) <= entry.rtol_time and abs(dv_rel) <= entry.rtol_value)
            else:
                row.update(time=np.nan, value=np.nan, err_time=np.nan, err_value=np.nan, ok=False)
            rows.append(row)
    return rows


def compare_crater_reference(deck, crater: dict | None) -> list[dict]:
    """Rows comparing ``reference.crater`` with the run's crater figures (none without one)."""
    ref = deck.reference
    if ref is None or ref.crater is None:
        return []
    return compare_crater(crater, ref.crater)
