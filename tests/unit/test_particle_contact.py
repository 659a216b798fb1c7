"""Penalty contact between unbonded SPH particles (arlequin/contact/particles.py)."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from arlequin.contact.particles import (
    KAPPA_PARTICLES,
    PARTNER_BOUND,
    SKIN_FRACTION,
    ParticleContact,
)
from arlequin.deck import DeckError, load_deck_text
from arlequin.model.builder import build_model
from arlequin.stepping.solver import Observer, run
from tests.unit.impact_scene import run_observed

S = 1e-3  # lattice spacing of every deck here (m)

# two 4 x 4 x 4 blocks of a soft elastic material, the upper one offset by half a spacing in x
# and y (its particles face the gaps of the lower face: oblique pairs, up to 4 partners each)
TWO_BLOCKS = """
materials:
  soft: {model: elastic, density: 2300, young: 30 MPa, poisson: 0.2}
parts:
  lower:
    kind: sph
    material: soft
    region: {box: {min: [0, 0, 0], max: ["4 mm", "4 mm", "4 mm"]}}
    spacing: 1 mm
    viscosity: {linear: 0, quadratic: 0}
  upper:
    kind: sph
    material: soft
    region: {box: {min: ["0.5 mm", "0.5 mm", "4.5 mm"], max: ["4.5 mm", "4.5 mm", "8.5 mm"]}}
    spacing: 1 mm
    viscosity: {linear: 0, quadratic: 0}
initial:
  - {velocity: [0, 0, 2], parts: [lower]}
  - {velocity: [0, 0, -1], parts: [upper]}
contacts:
  - {parts: [lower, upper]}
time: {end: 1 ms, safety: 0.9}
output:
  fields: null
"""

# one 4 x 4 x 6 block with its self-contact (the tests cut it along z = 3 mm)
ONE_BLOCK = """
materials:
  soft: {model: elastic, density: 2300, young: 30 MPa, poisson: 0.2}
parts:
  slab:
    kind: sph
    material: soft
    region: {box: {min: [0, 0, 0], max: ["4 mm", "4 mm", "6 mm"]}}
    spacing: 1 mm
    viscosity: {linear: 0, quadratic: 0}
contacts:
  - {parts: [slab, slab]}
time: {end: 0.5 ms, safety: 0.9}
output:
  fields: null
"""


class _Rows(Observer):
    """Per step: t, kinetic, strain + hourglass, contact, total, momentum (3), the centre-of-mass
    velocities along z of the two bodies (zones, or the halves z < / > ``cut`` of zone 0) at t^n,
    and the least distance between a particle of one body and one of the other."""

    def __init__(self, cut=None):
        self.cut = cut
        self.rows = []

    def _bodies(self, model):
        if self.cut is None:
            return [(z, slice(None)) for z in model.zones]
        z = model.zones[0]
        return [(z, z.X[:, 2] < self.cut), (z, z.X[:, 2] > self.cut)]

    def sample(self, step, t, model, bal, dt):
        (za, ia), (zb, ib) = self._bodies(model)
        vz = [float(np.sum(z.mass[i] * (z.v[i, 2] + 0.5 * dt * z.a[i, 2])) / np.sum(z.mass[i]))
              for z, i in ((za, ia), (zb, ib))]
        xa, xb = (za.X + za.u)[ia], (zb.X + zb.u)[ib]
        dmin = float(np.sqrt(np.min(((xa[:, None, :] - xb[None, :, :]) ** 2).sum(axis=2))))
        self.rows.append([t, bal.kinetic, bal.internal + bal.hourglass, bal.contact, bal.total,
                          *bal.momentum, *vz, dmin])


def _run(text, tmp_path, overrides=()):
    return run_observed(_Rows(), text, tmp_path, overrides)


@pytest.fixture(scope="module")
def collision(tmp_path_factory):
    return {s: _run(TWO_BLOCKS, tmp_path_factory.mktemp("blocks"), [f"time.safety={s}"]) for s in (0.9, 0.45)}


# ----------------------------------------------------------------------------- two blocks
def test_colliding_blocks_conserve_momentum_to_round_off(collision):
    model, r = collision[0.9]
    m = model.zones[0].mass.sum()
    p0 = m * 2.0 - m * 1.0
    assert r[0, 7] == pytest.approx(p0, rel=1e-14)
    # every pair force is computed from both sides with negated differences: f_ij = -f_ji exactly,
    # what is left is the round-off of the sums (a few ulps of the largest impulse m v)
    assert np.max(np.abs(r[:, 5:8] - r[0, 5:8])) < 1e-14 * m * 2.0
    assert r[:, 3].max() > 0.0 and model.contacts[0].peak_force > 0.0


def test_colliding_blocks_bounce_apart_with_a_restitution_below_one(collision):
    model, r = collision[0.9]
    c = model.contacts[0]
    v_before = r[0, 8] - r[0, 9]
    v_after = r[-1, 8] - r[-1, 9]
    e = -v_after / v_before
    print(f"restitution {e:.4f}, least distance {r[:, 10].min() / S:.3f} d_c, rebuilds {c.rebuilds} "
          f"in {model.n_steps} steps, max partners {c.max_partners}, peak pair force {c.peak_force:.4g} N")
    assert v_before == pytest.approx(3.0, rel=1e-14)
    assert c.energy == 0.0 and c.count == 0 and r[-1, 10] > S  # separated at the end
    # e <= 1 by the energy balance: the relative kinetic energy e^2 E_rel after separation cannot
    # exceed E_rel plus the balance error; the inviscid collision of two equal elastic blocks
    # returns most of it (1D bar theory: e = 1), the rest stays in their vibrations (the offset
    # faces meet obliquely): 0.947 measured
    err = np.max(np.abs(r[:, 4] - r[0, 4]))
    e_rel = 0.5 * 0.5 * model.zones[0].mass.sum() * v_before**2
    assert 0.85 < e < np.sqrt(1.0 + err / e_rel)
    assert c.max_partners <= PARTNER_BOUND  # the stable-step bound holds (4 with this offset)


def test_colliding_blocks_do_not_interpenetrate(collision):
    model, r = collision[0.9]
    k = KAPPA_PARTICLES * 0.5 * model.zones[0].mass[0] / model.dt_stable**2
    # the 16 face pairs as springs between rigid blocks (reduced mass M/2): compression
    # v_rel sqrt(M / 2 / (16 k)) = 0.30 d_c; the blocks' own strain takes part of the energy, so
    # the least distance stays above d_c minus that (0.80 d_c measured)
    m_block = model.zones[0].mass.sum()
    squeeze = 3.0 * np.sqrt(0.5 * m_block / (16 * k))
    assert squeeze == pytest.approx(0.30 * S, rel=0.02)
    assert r[:, 10].min() > S - squeeze


def test_colliding_blocks_energy_balance_closes_at_second_order(collision):
    err = {}
    for s, (_, r) in collision.items():
        e0 = r[0, 4]
        err[s] = np.max(np.abs(r[:, 4] - e0)) / e0
    print(f"energy error: {err}")
    # kinetic + strain + hourglass + contact is conserved by the leapfrog up to O(dt^2)
    assert err[0.9] < 3e-3
    assert err[0.45] < err[0.9] / 3.0


def test_half_model_with_a_symmetry_plane_collides_as_the_full_model(tmp_path):
    # the blocks centred on x = 0, then their halves x > 0 with the plane x = 0 mirrored: the pairs
    # with mirror images stand for those across the plane (arlequin/sph/mirror.py)
    full = TWO_BLOCKS.replace('min: [0, 0, 0], max: ["4 mm"', 'min: ["-2 mm", 0, 0], max: ["2 mm"').replace(
        'min: ["0.5 mm", "0.5 mm", "4.5 mm"], max: ["4.5 mm"', 'min: ["-2 mm", "0.5 mm", "4.5 mm"], max: ["2 mm"')
    half = full.replace('min: ["-2 mm"', "min: [0").replace(
        "contacts:", "constraints:\n  - {symmetry: x, where: {plane: {x: 0}}}\ncontacts:")
    (mf, rf), (mh, rh) = _run(full, tmp_path), _run(half, tmp_path)
    assert [z.physics.n_all for z in mh.zones] == [64, 64] and [z.n for z in mh.zones] == [32, 32]
    assert rf[:, 3].max() > 0.0
    # the modelled half holds half of every energy, contact included, and moves as the full
    # model's half to round-off (the sums run in another order)
    assert np.allclose(rh[:, 3], 0.5 * rf[:, 3], rtol=1e-12, atol=1e-12 * rf[:, 3].max())
    for zf, zh in zip(mf.zones, mh.zones):
        at = {tuple(np.round(x / S * 2).astype(int)): i for i, x in enumerate(zf.X)}
        same = np.array([at[tuple(np.round(x / S * 2).astype(int))] for x in zh.X])
        assert np.max(np.abs(zh.u - zf.u[same])) < 1e-12 * np.max(np.abs(zf.u))


# ----------------------------------------------------------------------------- self-contact
def _cut(model, z_cut):
    """Remove the bonds crossing the plane z = z_cut of zone 0; returns the number removed."""
    sph = model.zones[0].physics
    nl = sph.neighbours
    X = model.zones[0].X
    across = (X[nl.row, 2] < z_cut) != (X[nl.idx, 2] < z_cut)
    sph.remove_bonds(across)
    return int(across.sum())


def _halves_approach(model):
    """The lower half at +2 m/s, the upper at -1 m/s: their centre of mass moves, so the kinetic
    energy never comes near 0 (where the leapfrog estimate of it may dip below 0 by O(dt^2) and the
    solver's balance check would stop the run)."""
    z = model.zones[0]
    z.v[:, 2] = np.where(z.X[:, 2] < 3e-3, 2.0, -1.0)


def test_self_contact_repels_a_block_cut_in_two_and_the_halves_bounce(tmp_path):
    model = build_model(load_deck_text(ONE_BLOCK, tmp_path))
    c = model.contacts[0]
    assert isinstance(c, ParticleContact) and c.a == c.b == 0
    assert c.distance == S and c.skin == pytest.approx(SKIN_FRACTION * S, rel=1e-15)
    assert _cut(model, 3e-3) > 0
    _halves_approach(model)
    rows = _Rows(cut=3e-3)
    run(model, rows)
    r = np.array(rows.rows)
    e = -(r[-1, 8] - r[-1, 9]) / (r[0, 8] - r[0, 9])
    print(f"self-contact: restitution {e:.4f}, least distance {r[:, 10].min() / S:.3f} d_c, rebuilds {c.rebuilds}")
    assert r[:, 3].max() > 0.0  # the halves met through the contact, not through bonds
    assert r[-1, 10] > S and c.energy == 0.0  # and bounced apart
    # two equal aligned halves: the 1D theory of equal bars gives e = 1, up to the energy error
    e0 = r[0, 4]
    err = np.max(np.abs(r[:, 4] - e0))
    e_rel = 0.5 * 0.25 * model.zones[0].mass.sum() * 3.0**2
    assert 0.95 < e < np.sqrt(1.0 + err / e_rel)
    m = model.zones[0].mass.sum()
    assert np.max(np.abs(r[:, 5:8] - r[0, 5:8])) < 1e-14 * m * 2.0


def test_bonded_pairs_closer_than_the_contact_distance_do_not_repel(tmp_path):
    model = build_model(load_deck_text(ONE_BLOCK.replace("end: 0.5 ms", "end: 0.15 ms"), tmp_path))
    _halves_approach(model)  # the same compression, bonds intact
    rows = _Rows(cut=3e-3)
    run(model, rows)
    r = np.array(rows.rows)
    assert r[:, 10].min() < 0.97 * S  # bonded pairs came within d_c ...
    assert np.all(r[:, 3] == 0.0) and model.contacts[0].peak_force == 0.0  # ... with no contact force


def test_a_bond_broken_while_compressed_touches_at_its_distance_and_resists_further_approach(tmp_path):
    text = ONE_BLOCK.replace("{parts: [slab, slab]}", "{parts: [slab, slab], contact_distance: 1.2 mm}")
    model = build_model(load_deck_text(text, tmp_path))
    z = model.zones[0]
    c = model.contacts[0]
    c.apply(model.zones)
    assert c.count == 0 and c.rebuilds == 1  # every pair within 1.2 mm is bonded
    f0 = z.f_int.copy()
    removed = _cut(model, 3e-3)
    c.apply(model.zones)
    # the face pairs across the cut are at s < d_c = 1.2 s: a bond broken there touches at its
    # present distance, so breaking it creates no contact force and no contact energy
    assert removed > 0 and c.count == 0 and c.energy == 0.0
    assert np.array_equal(z.f_int, f0)
    # the upper half pushed 0.1 s down, between two list builds: those pairs resist with
    # k (s - r) = k 0.1 s (their contact distance is s, not d_c)
    above = z.X[:, 2] > 3e-3
    z.u[above, 2] -= 0.1 * S
    z.f_int[:] = 0.0
    c.apply(model.zones)
    assert c.rebuilds == 1 and c.count == 2 * 16
    k = KAPPA_PARTICLES * 0.5 * z.mass[0] / model.dt_stable**2
    below = np.abs(z.X[:, 2] - 2.5e-3) < 1e-9
    assert np.allclose(z.f_int[below, 2], k * 0.1 * S, rtol=1e-9, atol=0)
    assert c.energy == pytest.approx(16 * 0.5 * k * (0.1 * S) ** 2, rel=1e-9)
    # and pulled back beyond s, then pushed to 0.95 s: the distance stays s (it only grows
    # while the pair separates, up to d_c = 1.2 s; here it separated to 1.05 s)
    z.u[above, 2] += 0.15 * S
    c.apply(model.zones)
    assert c.energy == 0.0
    z.u[above, 2] -= 0.1 * S
    z.f_int[:] = 0.0
    c.apply(model.zones)
    assert np.allclose(z.f_int[below, 2], k * 0.1 * S, rtol=1e-9, atol=0)


# ----------------------------------------------------------------------------- kernel level
def _cloud(tmp_path, seed=3, jitter=0.3, bonds_kept=0.0):
    """The self-contact block with its bonds removed (all, or all but a random share
    ``bonds_kept``) and random displacements (|u_i| < jitter s per component): many oblique pairs
    within d_c = 1.5 s."""
    text = ONE_BLOCK.replace("{parts: [slab, slab]}", "{parts: [slab, slab], contact_distance: 1.5 mm}")
    model = build_model(load_deck_text(text, tmp_path))
    z = model.zones[0]
    rng = np.random.default_rng(seed)
    z.physics.remove_bonds(rng.uniform(size=z.physics.neighbours.nnz) >= bonds_kept)
    model.contacts[0].apply(model.zones)  # the broken bonds touch at their reference distances
    z.u[:] = rng.uniform(-jitter, jitter, z.u.shape) * S
    return model


def _contact_distances(model, c):
    """(n, n) m: the contact distance of every pair after the last apply (d_c, or a broken
    bond's own: min(d_c, max(reference distance, present distance)), as _cloud breaks them at
    the reference positions)."""
    z = model.zones[0]
    nl = z.physics.neighbours
    d = np.full((z.n, z.n), c.distance)
    x = z.X + z.u
    broken = nl.active == 0
    i, j = nl.row[broken], nl.idx[broken]
    r_ref = np.linalg.norm(z.X[i] - z.X[j], axis=1)
    r_now = np.linalg.norm(x[i] - x[j], axis=1)
    d[i, j] = np.minimum(c.distance, np.maximum(np.minimum(c.distance, r_ref), r_now))
    return d


def test_contact_force_is_minus_the_gradient_of_the_contact_energy(tmp_path):
    model = _cloud(tmp_path)
    z, c = model.zones[0], model.contacts[0]
    z.f_int[:] = 0.0
    c.apply(model.zones)
    f = -z.f_int.copy()  # the force on the particles (f_int is resisting)
    assert c.count > 50 and c.max_partners >= 3
    h = 1e-7 * S
    u0 = z.u.copy()
    grad = np.empty_like(f)
    for i in range(z.n):
        for k in range(3):
            z.u[:] = u0
            z.u[i, k] += h
            ep = c.probe(model.zones)[1]
            z.u[i, k] -= 2 * h
            em = c.probe(model.zones)[1]
            grad[i, k] = (ep - em) / (2 * h)
    scale = np.max(np.abs(f))
    # phi = k delta^2 / 2 is C1 with a piecewise-constant second derivative: the central
    # difference is exact but for round-off (E ~ 1e-6 J, h = 1e-10 m: ~1e-9 of the force)
    assert np.max(np.abs(f + grad)) < 1e-6 * scale


@pytest.mark.parametrize("far", [0.0, 1.0], ids=["dense_cells", "sorted_keys"])
def test_forces_match_a_brute_force_sum_over_all_unbonded_pairs(tmp_path, far):
    # half the bonds removed at random; with one particle flung 1 m away the cell grid is far
    # larger than the points and the search goes through its sorted keys instead of the table
    model = _cloud(tmp_path, bonds_kept=0.5)
    z, c = model.zones[0], model.contacts[0]
    z.u[0] += far
    z.f_int[:] = 0.0
    c.apply(model.zones)
    nl = z.physics.neighbours
    bonded = np.zeros((z.n, z.n), dtype=bool)
    bonded[nl.row, nl.idx] = nl.active != 0
    x = z.X + z.u
    d = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(d, axis=2)
    dist = _contact_distances(model, c)
    near = (r < dist) & ~bonded & ~np.eye(z.n, dtype=bool)
    mu = np.outer(z.mass, z.mass) / np.add.outer(z.mass, z.mass)
    k = c.k_per_mu * mu
    mag = np.where(near, k * (dist - r) / np.where(near, r, 1.0), 0.0)
    f = (mag[:, :, None] * d).sum(axis=1)
    assert near.sum() > 100 and (~bonded[near]).all()
    assert np.allclose(-z.f_int, f, rtol=0, atol=1e-12 * np.abs(f).max())
    assert c.energy == pytest.approx(0.25 * np.sum(np.where(near, k * (dist - r) ** 2, 0.0)), rel=1e-12)
    assert c.count == int(near.any(axis=1).sum())


def test_pair_forces_cancel_and_results_do_not_depend_on_threads_or_list_age(tmp_path):
    model = _cloud(tmp_path)
    z, c = model.zones[0], model.contacts[0]
    out = {}
    for threads in (1, 2):
        numba.set_num_threads(threads)
        z.f_int[:] = 0.0
        c.apply(model.zones)
        out[threads] = z.f_int.copy()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert np.array_equal(out[1], out[2])
    assert np.max(np.abs(out[1].sum(axis=0))) < 1e-14 * np.abs(out[1]).sum()
    # an old list (built 0.1 s away, within skin/2) and a fresh one give the same bits
    u = z.u.copy()
    z.u += 0.1 * c.skin
    c.apply(model.zones)
    z.u[:] = u
    z.f_int[:] = 0.0
    built = c.rebuilds
    c.apply(model.zones)
    assert c.rebuilds == built
    fresh = ParticleContact("fresh", 0, 0, c.distance, c.skin, c.k_const, c.k_per_mu)
    state = c.state_arrays()  # the broken bonds' contact distances, and a list built anew
    state["built"] = np.array(False)
    fresh.load_state_arrays(state)
    f_old = z.f_int.copy()
    z.f_int[:] = 0.0
    fresh.apply(model.zones)
    assert np.array_equal(f_old, z.f_int) and fresh.energy == c.energy


def test_checkpoint_restores_the_lists_and_the_rebuild_schedule(tmp_path):
    model = _cloud(tmp_path, jitter=0.1)
    z, c = model.zones[0], model.contacts[0]
    rng = np.random.default_rng(5)
    steps = rng.uniform(-0.06, 0.06, (12,) + z.u.shape) * S
    for du in steps[:6]:
        z.u += du
        c.apply(model.zones)
    other = ParticleContact("copy", 0, 0, c.distance, c.skin, c.k_const, c.k_per_mu)
    other.load_state_arrays({k: np.array(a) for k, a in c.state_arrays().items()})
    for du in steps[6:]:
        z.u += du
        z.f_int[:] = 0.0
        c.apply(model.zones)
        f1 = z.f_int.copy()
        z.f_int[:] = 0.0
        other.apply(model.zones)
        assert np.array_equal(f1, z.f_int) and other.energy == c.energy
        assert other.rebuilds == c.rebuilds
    assert c.rebuilds > 2


# ----------------------------------------------------------------------------- deck
def _issue(text, tmp_path, path):
    with pytest.raises(DeckError) as info:
        load_deck_text(text, tmp_path)
    found = [i for i in info.value.issues if i.path == path]
    assert found, str(info.value)
    return str(found[0])


def test_deck_refuses_a_self_contact_of_an_fe_or_rigid_part(tmp_path):
    fe = ONE_BLOCK.replace("kind: sph", "kind: fe").replace(
        'region: {box: {min: [0, 0, 0], max: ["4 mm", "4 mm", "6 mm"]}}\n    spacing: 1 mm\n'
        "    viscosity: {linear: 0, quadratic: 0}",
        'mesh: {box: {min: [0, 0, 0], max: ["4 mm", "4 mm", "6 mm"], cells: [2, 2, 3]}}')
    assert "needs an sph part (slab is fe)" in _issue(fe, tmp_path, "contacts.0.parts")
    rigid = ONE_BLOCK.replace("{parts: [slab, slab]}", "{parts: [ball, ball]}").replace(
        "parts:\n  slab:", "parts:\n  ball:\n    kind: rigid\n    material: steel\n"
        "    shape: {sphere: {radius: 2 mm}}\n    tip: [0, 0, \"10 mm\"]\n  slab:").replace(
        "materials:\n", "materials:\n  steel: {model: rigid, density: 7850}\n")
    assert "needs an sph part (ball is rigid)" in _issue(rigid, tmp_path, "contacts.0.parts")
    both = rigid.replace("{parts: [ball, ball]}", "{parts: [ball, slab], skin: 0.2 mm}")
    assert "only for a contact between sph parts" in _issue(both, tmp_path, "contacts.0.skin")


def test_deck_contact_distance_and_skin_reach_the_contact(tmp_path):
    text = ONE_BLOCK.replace("{parts: [slab, slab]}", "{parts: [slab, slab], contact_distance: 0.8 mm, skin: 0.1 mm}")
    c = build_model(load_deck_text(text, tmp_path)).contacts[0]
    assert (c.distance, c.skin) == (pytest.approx(0.8e-3, rel=1e-15), pytest.approx(0.1e-3, rel=1e-15))
    assert c.k_const == 0.0 and c.k_per_mu > 0.0


# ----------------------------------------------------------------------------- friction
def test_friction_of_a_sliding_pair_is_mu_times_its_normal_force_and_opposes_the_slip():
    from arlequin.contact.particles import contact_forces

    x = np.array([[0.0, 0.0, 0.0], [0.9, 0.0, 0.0]])  # a pair at 0.9 d_c: f_n = k (d_c - r) = 10 N
    v = np.array([[0.3, 2.0, 0.0], [0.0, 0.0, 0.0]])  # a normal approach (no friction) and a slip
    vptr = np.array([0, 1, 2])
    vidx = np.array([1, 0])
    args = (x, x, np.arange(2), np.zeros(2, dtype=np.int64), np.arange(2)[None, :].repeat(8, 0),
            np.ones(2), np.ones(2), vptr, vidx, np.full(2, -1), np.zeros(0, dtype=np.uint8), np.zeros(0),
            1.0, 100.0, 0.0)  # fmt: skip

    def call(mu, v_reg, cap):
        f_int, ft, e, c, f = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), np.zeros(2, dtype=np.int64), np.zeros(2)
        contact_forces(*args, f_int, e, c, f, v, v, mu, v_reg, cap, ft)
        return f_int, ft

    f_free, _ = call(0.0, 1e-6, 1e12)
    # the normal force pushes 0 away from 1 (-x): f_int, the resisting force, is +10 N on it
    np.testing.assert_allclose(f_free, [[10.0, 0.0, 0.0], [-10.0, 0.0, 0.0]], rtol=1e-12)
    for mu, v_reg in ((0.5, 1e-6), (0.2, 1e-6), (0.5, 2.0)):
        f_int, ft = call(mu, v_reg, 1e12)
        want = -mu * 10.0 * 2.0 / np.sqrt(2.0**2 + v_reg**2)  # regularised Coulomb on |v_t| = 2 m/s
        np.testing.assert_allclose(ft[0], [0.0, want, 0.0], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(ft[1], -ft[0])  # equal and opposite, bit for bit
        np.testing.assert_array_equal(f_int, f_free - ft)
    # the cap: c <= cap mu_ij (mu_ij = 1/2 kg here)
    _, ft = call(0.5, 1e-6, 0.1)
    np.testing.assert_allclose(ft[0], [0.0, -0.1 * 0.5 * 2.0, 0.0], rtol=1e-12)


SLIDE = TWO_BLOCKS.replace("{velocity: [0, 0, 2], parts: [lower]}", "{velocity: [1.5, 0, 2], parts: [lower]}")


def test_friction_between_blocks_conserves_momentum_and_its_dissipation_closes_the_balance(tmp_path):
    """The colliding blocks with a tangential velocity: with friction 0.5 the faces drag each
    other, momentum stays exact, and the friction column closes the energy balance as tightly as
    the frictionless collision does."""
    out = {}
    for mu in (0.0, 0.5):
        text = SLIDE.replace("  - {parts: [lower, upper]}", f"  - {{parts: [lower, upper], friction: {mu}}}")
        rows = _Fric()
        model, r = run_observed(rows, text, tmp_path, ["time.end=0.5 ms"])
        out[mu] = (model, np.array(rows.rows))
    (_, free), (model, rub) = out[0.0], out[0.5]
    m = model.zones[0].mass.sum()
    p0 = np.array([m * 1.5, 0.0, m * 2.0 - m * 1.0])
    np.testing.assert_allclose(rub[:, 1:4], np.broadcast_to(p0, rub[:, 1:4].shape), rtol=0, atol=1e-14 * m * 2.0)
    # the tangential velocity of the lower block falls only with friction
    dvx_free, dvx_rub = free[0, 4] - free[-1, 4], rub[0, 4] - rub[-1, 4]
    assert abs(dvx_free) < 0.02 and dvx_rub > 0.1
    # the friction column is what closes the balance: without it the error would be its size
    e0 = rub[0, 0]
    err = np.max(np.abs(rub[:, 0] - e0)) / e0
    friction = rub[-1, 5]
    print(f"x velocity lost: {dvx_free:.4f} / {dvx_rub:.4f} m/s; friction {friction:.4g} J "
          f"({friction / e0:.3f} of the energy); energy error {err:.2e}")
    assert friction > 0.02 * e0 and err < 3e-3 and err < 0.1 * friction / e0


class _Fric(Observer):
    """Per step: total energy, momentum (3), the lower block's mean x velocity, friction (J)."""

    def __init__(self):
        self.rows = []

    def sample(self, step, t, model, bal, dt):
        z = model.zones[0]
        vx = float(np.sum(z.mass * (z.v[:, 0] + 0.5 * dt * z.a[:, 0])) / np.sum(z.mass))
        self.rows.append([bal.total, *bal.momentum, vx, bal.friction])


def test_friction_with_a_symmetry_plane_gives_the_full_model_s_half(tmp_path):
    """The colliding blocks centred on x = 0, sliding along y (parallel to the plane) with
    friction 0.5, then their halves x > 0 with the plane mirrored: the mirror images carry the
    reflected velocities, so the half moves as the full model's half and dissipates half of its
    friction energy."""
    full = SLIDE.replace("{velocity: [1.5, 0, 2], parts: [lower]}", "{velocity: [0, 1.5, 2], parts: [lower]}")
    full = full.replace('min: [0, 0, 0], max: ["4 mm"', 'min: ["-2 mm", 0, 0], max: ["2 mm"').replace(
        'min: ["0.5 mm", "0.5 mm", "4.5 mm"], max: ["4.5 mm"', 'min: ["-2 mm", "0.5 mm", "4.5 mm"], max: ["2 mm"')
    full = full.replace("  - {parts: [lower, upper]}", "  - {parts: [lower, upper], friction: 0.5}")
    half = full.replace('min: ["-2 mm"', "min: [0").replace(
        "contacts:", "constraints:\n  - {symmetry: x, where: {plane: {x: 0}}}\ncontacts:")
    out = []
    for text in (full, half):
        rows = _Fric()
        model, _ = run_observed(rows, text, tmp_path, ["time.end=0.3 ms"])
        out.append((model, np.array(rows.rows)))
    (mf, rf), (mh, rh) = out
    assert [z.physics.n_all for z in mh.zones] == [64, 64]
    assert rf[-1, 5] > 0.005 * rf[0, 0]  # friction acted (0.9 % of the energy by 0.3 ms)
    np.testing.assert_allclose(rh[:, 5], 0.5 * rf[:, 5], rtol=1e-9, atol=1e-12 * rf[-1, 5])
    for zf, zh in zip(mf.zones, mh.zones):
        at = {tuple(np.round(x / S * 2).astype(int)): i for i, x in enumerate(zf.X)}
        same = np.array([at[tuple(np.round(x / S * 2).astype(int))] for x in zh.X])
        assert np.max(np.abs(zh.u - zf.u[same])) < 1e-10 * np.max(np.abs(zf.u))
