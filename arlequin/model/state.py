"""The model the solver steps: one struct of arrays per zone, and the resolved scene around them.

Every array is built once by :mod:`arlequin.model.builder`; the time loop only updates the
per-step arrays of :class:`ZoneState` (u, v, a, f_int, f_ext) and the physics' own buffers.
Points carry global ids (``ZoneState.gid``) so that a zone's arrays can later be split across
processes without losing who is who.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from arlequin.model.zone import ZonePhysics, copy_into


@dataclass
class ZoneState:
    """The degrees of freedom of one part (FE nodes, SPH particles, a rigid body's tip).

    Attributes
    ----------
    name, kind : str
        Part name and its deck kind (``"fe"``, ``"sph"``, ``"rigid"``); the solver never reads
        the kind: it calls ``physics`` (:class:`arlequin.model.zone.ZonePhysics`).
    physics : ZonePhysics
        Internal-force kernels, energies and fields of the zone.
    X : (n, 3) float64, m
        Reference positions.
    mass : (n,) float64, kg
        Lumped mass, weighted by the Arlequin weight in overlaps.
    weight : (n,) float64
        Arlequin weight of each point (weighted mass over unweighted mass).
    u, v, a : (n, 3) float64
        Displacement (m) at t^n, velocity (m/s) at t^{n-1/2}, acceleration (m/s^2) at t^n.
    f_int, f_ext : (n, 3) float64, N
        Internal (resisting) and external forces at t^n.
    free : (n, 3) bool
        False on fixed, symmetry or prescribed components.
    minv : (n, 3) float64, 1/kg
        1/mass on free components, 0 elsewhere.
    spacing : float, m
        The part's point spacing (smallest FE edge, SPH spacing): the default selection tolerance.
    node_sets : dict of str -> (k,) int64
        Named node sets of a mesh file.
    gid : (n,) int64
        Global id of each point (0 .. n-1 in a single-process run).
    n_owned : int or None
        Points owned by this process, the first rows (the others are ghosts of a decomposed run,
        copies of other ranks' points: :mod:`arlequin.parallel`); None: every point.
    """

    name: str
    kind: str
    physics: ZonePhysics
    X: np.ndarray
    mass: np.ndarray
    weight: np.ndarray
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    f_int: np.ndarray
    f_ext: np.ndarray
    free: np.ndarray
    minv: np.ndarray
    spacing: float
    node_sets: dict = field(default_factory=dict)
    gid: np.ndarray | None = None
    n_owned: int | None = None

    def __post_init__(self):
        if self.gid is None:
            self.gid = np.arange(self.X.shape[0], dtype=np.int64)

    @property
    def n(self) -> int:
        return self.X.shape[0]

    @property
    def owned(self) -> slice:
        """The rows of the owned points (all of them in a serial run): sums over the zone use it."""
        return slice(0, self.n_owned)

    #: the per-run arrays of a zone saved in a checkpoint (the rest is rebuilt from the deck)
    STATE_FIELDS = ("u", "v", "a", "f_int", "f_ext", "mass", "minv", "free")

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The zone's arrays and its physics' history (keys ``physics.<name>``) for a checkpoint."""
        out = {k: getattr(self, k) for k in self.STATE_FIELDS}
        out.update({f"physics.{k}": a for k, a in self.physics.state_arrays().items()})
        return out

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Copy a checkpoint's arrays back in place (:func:`copy_into` checks names and shapes)."""
        copy_into(self, {k: arrays[k] for k in self.STATE_FIELDS if k in arrays}, self.STATE_FIELDS,
                  self.name)
        self.physics.load_state_arrays({k[8:]: a for k, a in arrays.items() if k.startswith("physics.")})

    @classmethod
    def at_rest(cls, name: str, kind: str, physics: ZonePhysics, X: np.ndarray, mass: np.ndarray,
                weight: np.ndarray, spacing: float, node_sets: dict | None = None) -> ZoneState:
        """A zone with zero motion and forces, every component free (minv set by the builder)."""
        n = X.shape[0]
        return cls(name=name, kind=kind, physics=physics, X=X, mass=mass, weight=weight,
                   u=np.zeros((n, 3)), v=np.zeros((n, 3)), a=np.zeros((n, 3)),
                   f_int=np.zeros((n, 3)), f_ext=np.zeros((n, 3)),
                   free=np.ones((n, 3), dtype=bool), minv=np.zeros((n, 3)),
                   spacing=spacing, node_sets=node_sets or {})


@dataclass(frozen=True)
class Prescribed:
    """Prescribed velocity ``value * history(t)`` on component ``component`` of points ``index``."""

    zone: int
    index: np.ndarray
    component: int
    value: float
    history: object


@dataclass(frozen=True)
class NodalLoad:
    """External force ``share[k] * force * history(t)`` on point ``index[k]`` of a zone."""

    zone: int
    index: np.ndarray
    share: np.ndarray
    force: np.ndarray
    history: object


@dataclass(frozen=True)
class Gravity:
    """Body acceleration g (m/s^2) times ``history`` on every weighted mass of the zones ``zones``
    (indices into Model.zones)."""

    g: np.ndarray
    zones: tuple[int, ...]
    history: object


@dataclass(frozen=True)
class Probe:
    """A probe: ``reduce_k(w_k q[index_k, component])`` of a zone's quantity ``q``."""

    name: str
    zone: int
    index: np.ndarray
    weights: np.ndarray
    quantity: str
    component: int
    reduce: str  # "dot" (interpolation, mean, sum) | "max" | "min"


@dataclass
class CouplingState:
    """An Arlequin coupling between zones ``fe`` and ``sph`` (indices into Model.zones)."""

    name: str
    fe: int
    sph: int
    operator: object
    overlap_elements: np.ndarray
    overlap_particles: np.ndarray


@dataclass
class Model:
    """Everything the solver steps, with the step it was built for.

    ``substeps`` is the number of fine steps per coarse step of the subcycled FE zones (1: no
    subcycling); ``subcycled`` maps each subcycled zone's name to its partition sizes. ``dt`` is
    the initial step, the largest the run takes (``time.update_every``: the step follows the
    motion, arlequin/stepping/solver.py); ``n_steps`` the run's last step as planned so far.
    """

    zones: list[ZoneState]
    couplings: list[CouplingState]
    prescribed: list[Prescribed]
    loads: list[NodalLoad]
    gravity: list[Gravity]
    probes: list[Probe]
    dt_stable: float
    dt: float
    n_steps: int
    warnings: list[str]
    substeps: int = 1
    #: penalty contacts rigid body <-> SPH zone (arlequin/contact/penalty.py)
    contacts: list = field(default_factory=list)
    subcycled: dict = field(default_factory=dict)
    #: checks at the coarse times, ``check(model, step, t)`` (arlequin/coupling/fe_damage.py)
    guards: list = field(default_factory=list)
    #: how the run re-estimates its step (arlequin/model/timestep.py StepPolicy); None: the step
    #: stays dt. A run whose step changes re-plans ``n_steps``, the last step, as it goes
    step_policy: object = None
    #: this rank's part of a decomposed run (:class:`arlequin.parallel.decompose.Decomposition`:
    #: halos, reductions); None in a serial run
    decomposition: object = None
    #: the zones (indices) of the rigid bodies that turn, whose attitude the stepper advances
    #: after each kick-drift (arlequin/contact/attitude.py)
    rotating: tuple = ()

    def subcycling(self) -> dict:
        """The subcycling ratio and each subcycled zone's partition sizes (for summary.json)."""
        return {"substeps": self.substeps, "coarse_dt": self.substeps * self.dt, "zones": dict(self.subcycled)}

    def sizes(self) -> dict:
        """Counts of nodes, elements, particles, neighbour pairs, multipliers (and rigid bodies)."""
        out = {"nodes": 0, "elements": 0, "particles": 0, "neighbours": 0, "multipliers": 0}
        for z in self.zones:
            for key, count in z.physics.sizes().items():
                out[key] = out.get(key, 0) + int(count)
        for c in self.couplings:
            out["multipliers"] += int(c.operator.n_multipliers)
        return out
