"""Arlequin coupling operators and multiplier step (METHOD.md §3, §5).

Small model: an FE bar x in [0, 3], section [0, 1]^2 (elements 0.5), and an SPH bar x in [2, 5]
(cell-centred lattice, spacing 0.25, h = 1.3 s); the overlap V_g is x in [2, 3] (8 elements,
27 multiplier rows). Masses are rho V, weighted by alpha in V_g (METHOD.md §2).
"""

from __future__ import annotations

import numpy as np
import pytest

from arlequin.coupling.arlequin import Coupling, CouplingError
from arlequin.coupling.mls import MLSError
from arlequin.fe.hex8 import NODE_SIGNS

RHO = 2300.0
S = 0.25
DT = 1e-3


def box_mesh(n, lo, hi):
    """Structured hexahedra, VTK node order; node (i, j, k) has id (i (ny+1) + j)(nz+1) + k."""
    n = np.asarray(n)
    axes = [np.linspace(lo[d], hi[d], n[d] + 1) for d in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    ijk = np.stack(np.meshgrid(*[np.arange(m) for m in n], indexing="ij"), -1).reshape(-1, 3)
    c = ijk[:, None, :] + ((NODE_SIGNS + 1) // 2).astype(np.int64)[None]
    conn = (c[..., 0] * (n[1] + 1) + c[..., 1]) * (n[2] + 1) + c[..., 2]
    return X, conn.astype(np.int32)


def lattice(n, lo, s):
    axes = [lo[d] + (np.arange(n[d]) + 0.5) * s for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def hex_volumes(X, conn):
    """Exact volumes of trilinear hexahedra (8-point Gauss is exact for det J)."""
    from arlequin.fe.hex8 import gauss_rule, shape_gradients

    xi, w = gauss_rule(2)
    J = np.einsum("gak,eai->egik", shape_gradients(xi), X[conn])
    return np.linalg.det(J) @ w


def model(alpha_fe=0.001, distort=0.0, affine=None, spacing=S, fixed_fe=None, fixed_sph=None,
          operator="l2", **kw):
    """Build the test coupling (the l2 form of METHOD.md §3 unless said); returns (coupling, dict of arrays)."""
    fe_X, conn = box_mesh((6, 2, 2), (0.0, 0.0, 0.0), (3.0, 1.0, 1.0))
    nx = int(round(3.0 / spacing))
    ns = int(round(1.0 / spacing))
    sph_X = lattice((nx, ns, ns), (2.0, 0.0, 0.0), spacing)
    if distort:
        rng = np.random.default_rng(7)
        fe_X = fe_X + rng.uniform(-distort, distort, fe_X.shape)
    centroid = fe_X[conn].mean(axis=1)
    overlap = np.flatnonzero((centroid[:, 0] > 2.0) & (centroid[:, 0] < 3.0))
    vol_sph = spacing**3
    if affine is not None:
        A, b = affine
        fe_X = fe_X @ A.T + b
        sph_X = sph_X @ A.T + b
        vol_sph *= abs(np.linalg.det(A))
    alpha_e = np.ones(len(conn))
    alpha_e[overlap] = alpha_fe
    m_fe = np.zeros(len(fe_X))
    np.add.at(m_fe, conn.ravel(), np.repeat(RHO * hex_volumes(fe_X, conn) * alpha_e / 8.0, 8))
    in_vg = np.zeros(len(sph_X), bool)
    in_vg[:] = (sph_X[:, 0] < sph_X[:, 0].min() + 1.0) if affine is None else False
    m_sph = RHO * vol_sph * np.where(in_vg, 1.0 - alpha_fe, 1.0)
    ff = np.zeros((len(fe_X), 3), bool) if fixed_fe is None else fixed_fe(fe_X)
    fs = np.zeros((len(sph_X), 3), bool) if fixed_sph is None else fixed_sph(sph_X)
    h = 1.3 * spacing
    c = Coupling.build(fe_X, conn, overlap, sph_X, h, "cubic_spline", m_fe, m_sph, ff, fs, operator=operator, **kw)
    return c, dict(
        fe_X=fe_X, conn=conn, overlap=overlap, sph_X=sph_X, m_fe=m_fe, m_sph=m_sph, ff=ff, fs=fs
    )


def random_state(d, seed=0):
    rng = np.random.default_rng(seed)
    nn, npart = len(d["fe_X"]), len(d["sph_X"])
    a_fe, v_fe = rng.normal(size=(nn, 3)), rng.normal(size=(nn, 3))
    a_sph, v_sph = rng.normal(size=(npart, 3)), rng.normal(size=(npart, 3))
    for a in (a_fe, v_fe):
        a[d["ff"]] = 0.0
    for a in (a_sph, v_sph):
        a[d["fs"]] = 0.0
    return a_fe, a_sph, v_fe, v_sph


def constraint(c, x_fe, x_sph):
    return c.L_fe @ x_fe - c.L_sph @ x_sph


def roundoff_scale(c, x_fe, x_sph):
    """max over rows of |L_FE| |x_FE| + |L_SPH| |x_SPH|: the size of the terms that cancel in
    the constraint, against which its floating-point residual (~ n_terms eps) is measured."""
    return (abs(c.L_fe) @ np.abs(x_fe) + abs(c.L_sph) @ np.abs(x_sph)).max()


@pytest.fixture(scope="module")
def plain():
    return model()


@pytest.fixture(scope="module", params=["l2", "h1"])
def distorted(request):
    """The distorted model with each coupling form: every property below holds for both."""
    return model(distort=0.08, operator=request.param)


def test_fe_and_sph_rows_sum_alike_so_coupling_forces_cancel(distorted):
    # sum_b N_b = sum_j M_j = 1 at each Gauss point => L_FE 1 = L_SPH 1 to round-off.
    c, d = distorted
    rf = c.L_fe @ np.ones(len(d["fe_X"]))
    rs = c.L_sph @ np.ones(len(d["sph_X"]))
    assert np.abs(rf - rs).max() <= 1e-14 * rf.max()


def test_row_sums_are_shape_function_integrals_and_total_is_the_overlap_volume(plain):
    # Regular mesh: int N_a over an element is V_e / 8, so row a sums to (elements of V_g
    # around a) * V_e / 8 and all rows to |V_g| = 1 * 1 * 1.
    c, d = plain
    ve = 0.5**3
    n_around = np.zeros(len(d["fe_X"]))
    np.add.at(n_around, d["conn"][d["overlap"]].ravel(), 1.0)
    rows = np.asarray(c.L_fe.sum(axis=1)).ravel()
    np.testing.assert_allclose(rows, n_around[c.fe_nodes] * ve / 8.0, rtol=1e-14, atol=0)
    assert abs(rows.sum() - 1.0) <= 1e-14
    assert abs(c.overlap_volume - 1.0) <= 1e-14


def test_total_row_sum_is_the_overlap_volume_on_a_skewed_mesh():
    A = np.array([[1.0, 0.3, 0.1], [0.0, 1.2, -0.2], [0.1, 0.0, 0.9]])
    c, d = model(affine=(A, np.array([0.5, -1.0, 2.0])))
    vol = abs(np.linalg.det(A))  # |V_g| = 1 before the map
    assert abs(c.L_fe.sum() - vol) <= 1e-13 * vol
    assert abs(c.L_sph.sum() - vol) <= 1e-13 * vol


def test_L_fe_is_the_consistent_mass_matrix_per_unit_density(plain):
    # Rectangular hexahedron: int N_a N_b = V/64 prod_d (1 + s_ad s_bd / 3) (2-point Gauss exact).
    c, d = plain
    e = d["overlap"][0]
    nodes = d["conn"][e]
    ref = 0.5**3 / 64.0 * np.prod(1.0 + NODE_SIGNS[:, None, :] * NODE_SIGNS[None, :, :] / 3.0, 2)
    # the element's own contribution: L_FE restricted to a node owned by this element alone
    corner = [a for a in range(8) if np.sum(d["conn"][d["overlap"]] == nodes[a]) == 1]
    assert corner, "an overlap corner node belongs to one element"
    a = corner[0]
    row = np.searchsorted(c.fe_nodes, nodes[a])
    got = c.L_fe[row].toarray().ravel()[nodes]
    np.testing.assert_allclose(got, ref[a], rtol=1e-14, atol=0)


def test_linear_field_given_to_both_zones_satisfies_the_constraint_exactly(distorted):
    # Isoparametric FE interpolation and first-order MLS both reproduce u = c + G X at every
    # Gauss point, so L_FE u_FE = L_SPH u_SPH with the same quadrature.
    c, d = distorted
    rng = np.random.default_rng(3)
    G, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    u_fe, u_sph = d["fe_X"] @ G.T + b, d["sph_X"] @ G.T + b
    scale = np.abs(c.L_fe @ u_fe).max()
    assert np.abs(constraint(c, u_fe, u_sph)).max() <= 1e-14 * scale
    assert c.velocity_residual(u_fe, u_sph) <= 1e-14 * scale


def test_consistent_linear_accelerations_get_no_correction(distorted):
    # u = c + G X (any uniform or linear strain) given to both zones meets the constraint, so
    # the right-hand side is round-off (~1e-16 |L a|) and so are lambda and the correction
    # (measured ~3e-15 relative; cond(B) ~ 2e4 bounds the amplification).
    c, d = distorted
    rng = np.random.default_rng(4)
    G, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    a_fe, a_sph = d["fe_X"] @ G.T + b, d["sph_X"] @ G.T + b
    a0_fe, a0_sph = a_fe.copy(), a_sph.copy()
    c.correct(a_fe, a_sph, np.zeros_like(a_fe), np.zeros_like(a_sph), DT)
    assert np.abs(a_fe - a0_fe).max() <= 1e-12 * np.abs(a0_fe).max()
    assert np.abs(a_sph - a0_sph).max() <= 1e-12 * np.abs(a0_sph).max()


def test_consistent_linear_velocities_and_accelerations_change_the_next_velocity_by_round_off(
    distorted,
):
    # With a compatible linear velocity the drift term r/dt is round-off of v over dt: the
    # correction dt da of the next velocity stays at round-off of |v| (measured ~2e-14).
    c, d = distorted
    rng = np.random.default_rng(14)
    G, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    Gv, bv = rng.normal(size=(3, 3)), rng.normal(size=3)
    a_fe, a_sph = d["fe_X"] @ G.T + b, d["sph_X"] @ G.T + b
    v_fe, v_sph = d["fe_X"] @ Gv.T + bv, d["sph_X"] @ Gv.T + bv
    a0_fe, a0_sph = a_fe.copy(), a_sph.copy()
    c.correct(a_fe, a_sph, v_fe, v_sph, DT)
    vmax = max(np.abs(v_fe).max(), np.abs(v_sph).max())
    assert DT * np.abs(a_fe - a0_fe).max() <= 1e-13 * vmax
    assert DT * np.abs(a_sph - a0_sph).max() <= 1e-13 * vmax


def test_uniform_translation_with_no_free_acceleration_is_not_corrected(plain):
    c, d = plain
    v = np.array([3.0, -1.0, 2.0])
    v_fe = np.tile(v, (len(d["fe_X"]), 1))
    v_sph = np.tile(v, (len(d["sph_X"]), 1))
    a_fe, a_sph = np.zeros_like(v_fe), np.zeros_like(v_sph)
    c.correct(a_fe, a_sph, v_fe, v_sph, DT)
    # r = (L_FE 1 - L_SPH 1) v is round-off, so lambda and the coupling force vanish: the
    # velocity change dt a over the step stays at round-off of |v| (measured ~5e-15).
    assert c.last_residual <= 1e-15
    assert DT * max(np.abs(a_fe).max(), np.abs(a_sph).max()) <= 1e-13 * np.abs(v).max()


@pytest.mark.parametrize("which", ["plain", "distorted", "fixed"])
def test_corrected_accelerations_make_the_next_velocity_meet_the_constraint(
    which, plain, distorted
):
    if which == "fixed":
        c, d = model(
            fixed_fe=lambda X: np.isclose(X[:, [0]], 2.0) & np.array([True, False, True]),
            fixed_sph=lambda X: (X[:, [1]] < 0.2) & np.array([False, True, False]),
        )
    else:
        c, d = plain if which == "plain" else distorted
    a_fe, a_sph, v_fe, v_sph = random_state(d)
    r0 = constraint(c, v_fe, v_sph)
    c.correct(a_fe, a_sph, v_fe, v_sph, DT)
    assert c.last_residual == pytest.approx(np.abs(r0).max(), rel=1e-14)
    w_fe, w_sph = v_fe + DT * a_fe, v_sph + DT * a_sph
    scale = roundoff_scale(c, w_fe, w_sph)
    assert np.abs(constraint(c, w_fe, w_sph)).max() <= 1e-13 * scale


def test_coupling_forces_conserve_momentum(distorted):
    c, d = distorted
    a_fe, a_sph, v_fe, v_sph = random_state(d, seed=5)
    a0_fe, a0_sph = a_fe.copy(), a_sph.copy()
    c.correct(a_fe, a_sph, v_fe, v_sph, DT)
    f_fe = d["m_fe"][:, None] * (a_fe - a0_fe)
    f_sph = d["m_sph"][:, None] * (a_sph - a0_sph)
    total = f_fe.sum(axis=0) + f_sph.sum(axis=0)
    gross = np.abs(f_fe).sum(axis=0) + np.abs(f_sph).sum(axis=0)
    assert np.all(np.abs(total) <= 1e-14 * gross)


def test_fixed_components_get_no_correction_and_B_stays_regular():
    # All three components of the FE nodes on the overlap face x = 2 fixed, x of the particles
    # in the lowest layer y < 0.25 fixed: B is still factorisable and the constraint still met.
    c, d = model(
        fixed_fe=lambda X: np.repeat(np.isclose(X[:, [0]], 2.0), 3, axis=1),
        fixed_sph=lambda X: (X[:, [1]] < S) & np.array([True, False, False]),
    )
    assert c.n_factorisations == 2  # x differs from y, z; y and z share one factor
    assert c.active.all()
    assert c.b_rcond > 1e-12
    a_fe, a_sph, v_fe, v_sph = random_state(d, seed=6)
    a0_fe, a0_sph = a_fe.copy(), a_sph.copy()
    c.correct(a_fe, a_sph, v_fe, v_sph, DT)
    assert np.array_equal(a_fe[d["ff"]], a0_fe[d["ff"]])
    assert np.array_equal(a_sph[d["fs"]], a0_sph[d["fs"]])
    w_fe, w_sph = v_fe + DT * a_fe, v_sph + DT * a_sph
    assert np.abs(constraint(c, w_fe, w_sph)).max() <= 1e-13 * roundoff_scale(c, w_fe, w_sph)


def test_rows_with_only_fixed_components_are_dropped_and_get_no_multiplier():
    # z fixed everywhere (a plane-strain-like restraint): every z row of B is zero and dropped.
    c, d = model(
        fixed_fe=lambda X: np.zeros_like(X, bool) | np.array([False, False, True]),
        fixed_sph=lambda X: np.zeros_like(X, bool) | np.array([False, False, True]),
    )
    assert c.n_factorisations == 2
    assert c.active[:, :2].all() and not c.active[:, 2].any()
    a_fe, a_sph, v_fe, v_sph = random_state(d, seed=8)
    c.correct(a_fe, a_sph, v_fe, v_sph, DT)
    assert np.all(c.last_multipliers[:, 2] == 0.0)
    w_fe, w_sph = v_fe + DT * a_fe, v_sph + DT * a_sph
    assert np.abs(constraint(c, w_fe, w_sph)).max() <= 1e-13 * roundoff_scale(c, w_fe, w_sph)


def test_components_with_the_same_fixity_share_one_factorisation(plain):
    c, _ = plain
    assert c.n_factorisations == 1
    assert c.active.all()


def test_projection_makes_velocities_compatible_with_least_kinetic_energy_change(distorted):
    c, d = distorted
    _, _, v_fe, v_sph = random_state(d, seed=9)
    v0_fe, v0_sph = v_fe.copy(), v_sph.copy()
    c.project_velocities(v_fe, v_sph)
    assert c.velocity_residual(v_fe, v_sph) <= 1e-13 * roundoff_scale(c, v_fe, v_sph)
    # Optimality: the change is m-orthogonal to every compatible field (here a linear one).
    rng = np.random.default_rng(10)
    G, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    w_fe, w_sph = d["fe_X"] @ G.T + b, d["sph_X"] @ G.T + b
    dke = d["m_fe"][:, None] * (v_fe - v0_fe)
    dks = d["m_sph"][:, None] * (v_sph - v0_sph)
    inner = np.sum(dke * w_fe) + np.sum(dks * w_sph)
    gross = np.sum(np.abs(dke * w_fe)) + np.sum(np.abs(dks * w_sph))
    assert abs(inner) <= 1e-14 * gross


def test_projection_leaves_a_compatible_field_unchanged(distorted):
    c, d = distorted
    rng = np.random.default_rng(11)
    G, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    v_fe, v_sph = d["fe_X"] @ G.T + b, d["sph_X"] @ G.T + b
    v0_fe, v0_sph = v_fe.copy(), v_sph.copy()
    c.project_velocities(v_fe, v_sph)
    # B mu = -r with r at round-off: the change is round-off (measured ~3e-15 relative).
    assert np.abs(v_fe - v0_fe).max() <= 1e-12 * np.abs(v0_fe).max()
    assert np.abs(v_sph - v0_sph).max() <= 1e-12 * np.abs(v0_sph).max()


def test_coupling_power_is_the_power_of_the_applied_coupling_forces(distorted):
    c, d = distorted
    a_fe, a_sph, v_fe, v_sph = random_state(d, seed=12)
    a0_fe, a0_sph = a_fe.copy(), a_sph.copy()
    c.correct(a_fe, a_sph, v_fe, v_sph, DT)
    _, _, u_fe, u_sph = random_state(d, seed=13)
    f_fe = d["m_fe"][:, None] * (a_fe - a0_fe)
    f_sph = d["m_sph"][:, None] * (a_sph - a0_sph)
    power = np.sum(f_fe * u_fe) + np.sum(f_sph * u_sph)
    gross = np.sum(np.abs(f_fe * u_fe)) + np.sum(np.abs(f_sph * u_sph))
    assert abs(c.coupling_power(u_fe, u_sph) - power) <= 1e-14 * gross
    # on the compatible next half-step velocity the coupling does no work (lambda . r with
    # r ~ 1e-13 of the cancelling terms, measured 4e-14 of the gross power)
    p_next = c.coupling_power(v_fe + DT * a_fe, v_sph + DT * a_sph)
    assert abs(p_next) <= 1e-12 * gross


def test_gauss_order_follows_element_size_over_particle_spacing():
    assert model()[0].gauss_order == 2  # 0.5 / 0.25
    c, d = model(spacing=0.125)
    assert c.gauss_order == 4
    assert model(spacing=0.125, gauss_order=3)[0].gauss_order == 3
    rf = c.L_fe @ np.ones(len(d["fe_X"]))
    assert np.abs(rf - c.L_sph @ np.ones(len(d["sph_X"]))).max() <= 1e-14 * rf.max()


def test_mls_failure_at_a_gauss_point_names_the_overlap_element():
    fe_X, conn = box_mesh((2, 1, 1), (0.0, 0.0, 0.0), (1.0, 0.5, 0.5))
    sph_X = lattice((8, 4, 1), (0.0, 0.0, 0.0), S)  # one layer of particles: coplanar
    nn, npart = len(fe_X), len(sph_X)
    with pytest.raises(MLSError) as info:
        Coupling.build(
            fe_X, conn, np.array([1]), sph_X, 1.3 * S, "cubic_spline",
            np.ones(nn), np.ones(npart), np.zeros((nn, 3), bool), np.zeros((npart, 3), bool),
        )  # fmt: skip
    err = info.value
    assert err.element == 1 and err.gauss_point == 0
    assert "overlap element 1" in str(err)
    assert err.neighbour_count >= 4


def test_inverted_overlap_element_is_refused():
    fe_X, conn = box_mesh((1, 1, 1), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    conn = conn[:, [1, 0, 3, 2, 5, 4, 7, 6]]  # mirrored node order: det J < 0
    sph_X = lattice((4, 4, 4), (0.0, 0.0, 0.0), S)
    with pytest.raises(CouplingError, match="overlap element 0 is inverted"):
        Coupling.build(
            fe_X, conn, np.array([0]), sph_X, 1.3 * S, "cubic_spline",
            np.ones(8), np.ones(64), np.zeros((8, 3), bool), np.zeros((64, 3), bool),
        )  # fmt: skip


def test_correction_is_bitwise_identical_serial_parallel_and_whatever_the_thread_count(
    distorted, monkeypatch
):
    import numba

    import arlequin.coupling.arlequin as arl

    c_serial, d = distorted
    monkeypatch.setattr(arl, "PARALLEL_NNZ", 0)  # force the parallel kernels
    c_par, _ = model(distort=0.08, operator=c_serial.operator)
    runs = [(c_serial, 1)]
    if numba.config.NUMBA_NUM_THREADS >= 2:
        runs += [(c_par, 1), (c_par, 2), (c_par, 2)]
    out = []
    saved = numba.get_num_threads()
    try:
        for c, n in runs:
            numba.set_num_threads(n)
            a_fe, a_sph, v_fe, v_sph = random_state(d, seed=15)
            c.correct(a_fe, a_sph, v_fe, v_sph, DT)
            c.project_velocities(v_fe, v_sph)
            out.append((a_fe, a_sph, v_fe, v_sph, c.last_multipliers))
    finally:
        numba.set_num_threads(saved)
    for other in out[1:]:
        for x, y in zip(out[0], other, strict=True):
            assert np.array_equal(x, y)
