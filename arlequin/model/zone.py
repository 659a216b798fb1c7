"""The one interface every zone's physics answers: FE, SPH, rigid body, subcycled FE.

The solver, the recorder and the writers call these methods and never ask a zone its kind.
A new kind of zone (another element family, a peridynamic zone) is one module whose class
implements :class:`ZonePhysics`, plus one line in the builder's registry
(``arlequin.model.zones.ZONE_BUILDERS``).

State arrays (displacements, velocities, accelerations, masses, fixities) are not the
physics': they live in :class:`arlequin.model.state.ZoneState`, one struct of arrays per zone,
so that the central-difference kernels treat every zone alike.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ZonePhysics(Protocol):
    """What a zone's physics provides to the time loop and to the outputs (n points: nodes,
    particles or a body's reference point; SI units).

    Attributes
    ----------
    point_name : str
        What one point of the zone is called in messages: "node", "particle" or "body".
    """

    point_name: str

    # ------------------------------------------------------------------ per step
    def internal_forces(self, u: np.ndarray, v: np.ndarray, dt: float, f_int: np.ndarray) -> None:
        """Resisting forces f_int (n, 3) (N) at displacements u (n, 3) (m) and velocities
        v (n, 3) (m/s) (v^{n+1/2} inside the step, v^{-1/2} before the first), with the step
        dt (s) for rate-dependent materials, so that a = (F_ext - f_int) / m. Overwrites f_int."""

    def kick_external(self, f_ext: np.ndarray) -> None:
        """Adjust the external forces f_ext (n, 3) (N) of the step just evaluated to the force the
        kick uses (identity for every zone but a subcycled one)."""

    def viscous_forces(self) -> np.ndarray | None:
        """The dissipative part (n, 3) (N) of the last f_int, whose work is the ``viscous``
        energy column, or None when the zone has none."""

    def health(self) -> str | None:
        """None, or what is broken after the last internal_forces call (an inverted element),
        for the instability diagnosis."""

    def stable_dt(self, u: np.ndarray, v: np.ndarray) -> float:
        """Central-difference stable step (s) at the state (u, v), before the deck's safety
        factor; inf for a zone that does not limit the step."""

    # ------------------------------------------------------------------ energies (J)
    def strain_energy(self) -> float:
        """Stored (weighted) strain energy at the last internal_forces call."""

    def hourglass_energy(self) -> float:
        """Stored hourglass-control energy at the last internal_forces call."""

    def damage_dissipation(self) -> float:
        """Energy dissipated by the material so far."""

    def fracture_dissipation(self) -> float:
        """Energy released by fracture (removed SPH bonds) so far; 0.0 for a zone without."""

    # ------------------------------------------------------------------ outputs
    def field_mesh(self) -> tuple[str, np.ndarray | None]:
        """The cells of the fields: ("hexahedron", conn (ne, 8) int32) or ("points", None) on the
        zone's own points, or ("triangle", tris (nt, 3) int32) on points of the zone's own
        choosing (a rigid body's surface), which the zone then gives by
        :meth:`SurfaceFields.field_points`."""

    def field(self, name: str) -> tuple[str, np.ndarray] | None:
        """("cell" | "node", array) of a material field the zone holds: "stress" ((m, 6) Cauchy
        stress, Pa, order xx yy zz xy yz xz), "damage" ((m,) D); None if it has no such field."""

    def sizes(self) -> dict[str, int]:
        """Counts for summary.json and validate, e.g. {"nodes": .., "elements": ..}."""

    # ------------------------------------------------------------------ checkpoint
    def state_arrays(self) -> dict[str, np.ndarray]:
        """Every array of the physics that changes during a run and that the next step or the
        next sample reads (material history, last-call buffers, bonds), by name, for a
        checkpoint (arlequin/stepping/checkpoint.py). The arrays may be the zone's own: the
        caller writes them before the next step. Empty for a zone with no history."""

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Copy the arrays of :meth:`state_arrays` back in place (same names, shapes and types),
        so that the run goes on bit for bit; raise ValueError on a missing name or a shape."""


@runtime_checkable
class SurfaceFields(Protocol):
    """What a zone whose :meth:`ZonePhysics.field_mesh` is "triangle" provides besides: the points
    of its field block. (Zones whose fields live on their own points, FE and SPH, need not.)"""

    def field_points(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(points (nb, 3) m, source (nb,) int64): the reference coordinates of the field block's
        points, given the zone's reference points X (n, 3), and for each the zone point whose
        displacement, velocity, acceleration and node fields it shows (a rigid translation:
        block row i shows zone row source[i])."""

    def surface_motion(self, name: str, zone, dt: float) -> np.ndarray:
        """(nb, 3) "displacement" (m), "velocity" (m/s, v^n) or "acceleration" (m/s^2) of the
        block's points at t^n, from the zone's state ``zone`` (a ZoneState) and dt = dt^{n-1/2}
        (s): the zone point's own values where the block only translates with it."""


def copy_into(owner, arrays: dict[str, np.ndarray], names, where: str) -> None:
    """``owner.<name>[...] = arrays[name]`` for each name, in place (the kernels hold no copy, but
    views and other objects may share these arrays); ValueError on a missing name, another
    shape or another kind of number."""
    for name in names:
        if name not in arrays:
            raise ValueError(f"{where}: the checkpoint has no array {name!r}")
        dst, src = getattr(owner, name), np.asarray(arrays[name])
        if src.shape != dst.shape or src.dtype.kind != dst.dtype.kind:
            raise ValueError(f"{where}: checkpoint array {name!r} is {src.dtype}{list(src.shape)}, "
                             f"the model's {dst.dtype}{list(dst.shape)}")
        np.copyto(dst, src)
