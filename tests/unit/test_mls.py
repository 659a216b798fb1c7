"""First-order MLS shape functions (METHOD.md §4): consistency, support and failure reporting."""

from __future__ import annotations

import numpy as np
import pytest

from arlequin.coupling.mls import MLSError, mls_shape_functions
from arlequin.sph.kernels import KERNELS


def lattice(n, lo, s):
    """Cell-centred particle lattice of n[0] x n[1] x n[2] cells of size s from corner lo."""
    axes = [lo[d] + (np.arange(n[d]) + 0.5) * s for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


S = 0.5e-3  # particle spacing (m)
H = 1.3 * S  # smoothing length (m)


def jittered_block(seed=0):
    """8 x 6 x 5 cell-centred lattice, each particle moved by up to 0.3 s (scattered particles)."""
    rng = np.random.default_rng(seed)
    X = lattice((8, 6, 5), (0.0, 0.0, 0.0), S)
    return X + rng.uniform(-0.3 * S, 0.3 * S, X.shape)


def evaluation_points(seed=1):
    """Random interior points plus points on the faces, edges and corners of the block."""
    rng = np.random.default_rng(seed)
    hi = np.array([8, 6, 5]) * S
    inner = rng.uniform(0.0, 1.0, (200, 3)) * hi
    corners = np.stack(np.meshgrid(*[[0.0, h] for h in hi], indexing="ij"), -1).reshape(-1, 3)
    faces = rng.uniform(0.0, 1.0, (60, 3)) * hi
    faces[np.arange(60), rng.integers(0, 3, 60)] = 0.0  # on the three low faces
    return np.vstack([inner, corners, faces])


def brute_neighbour_count(x, X, h, kernel):
    w, _, _ = KERNELS[kernel]
    return sum(1 for Xj in X if w(float(np.linalg.norm(Xj - x)), h) > 0.0)


@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_mls_reproduces_linear_fields_exactly_at_scattered_points_inside_and_on_the_boundary(
    kernel,
):
    # First-order consistency: sum_j M_j(x) (c + G X_j) = c + G x for any x whose moment
    # matrix is regular, including one-sided neighbourhoods on faces and corners.
    X = jittered_block()
    pts = evaluation_points()
    M = mls_shape_functions(pts, X, H, kernel)
    rng = np.random.default_rng(2)
    G = rng.normal(size=(3, 3)) / S  # O(1) field variation over the block
    c = rng.normal(size=3)
    f = M @ (X @ G.T + c)
    exact = pts @ G.T + c
    assert np.abs(f - exact).max() <= 1e-12 * np.abs(exact).max()


@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_mls_shape_functions_form_a_partition_of_unity(kernel):
    M = mls_shape_functions(evaluation_points(), jittered_block(), H, kernel)
    assert np.abs(np.asarray(M.sum(axis=1)).ravel() - 1.0).max() <= 1e-13


def test_mls_rows_hold_exactly_the_particles_with_non_zero_kernel_weight():
    X = jittered_block()
    pts = evaluation_points()[:40]
    M = mls_shape_functions(pts, X, H)
    w = KERNELS["cubic_spline"][0]
    for i, x in enumerate(pts):
        expected = [j for j, Xj in enumerate(X) if w(float(np.linalg.norm(Xj - x)), H) > 0.0]
        assert M.indices[M.indptr[i] : M.indptr[i + 1]].tolist() == expected


def test_mls_matches_the_textbook_formula_with_the_unshifted_basis():
    # M_j(x) = p(x)^T A(x)^-1 p(X_j) w0 with p = [1, x, y, z] (METHOD.md §4), evaluated
    # independently; the shifted, scaled basis of the implementation spans the same space.
    X = jittered_block()
    pts = evaluation_points()[:10]
    M = mls_shape_functions(pts, X, H).toarray()
    w = KERNELS["cubic_spline"][0]
    for i, x in enumerate(pts):
        wj = np.array([w(float(np.linalg.norm(Xj - x)), H) for Xj in X])
        p = np.hstack([np.ones((len(X), 1)), X / S])  # unit change only, not a shift
        A = (p * wj[:, None]).T @ p
        ref = np.linalg.solve(A, np.r_[1.0, x / S]) @ (p * wj[:, None]).T
        assert np.abs(M[i] - ref).max() <= 1e-10 * np.abs(ref).max()


def test_mls_is_translation_invariant_far_from_the_origin():
    # The basis is shifted to the evaluation point, so moving the whole scene by 100 m (2e5
    # spacings) changes nothing but round-off in the coordinates (~1e-16 * 100 m / s = 2e-11).
    X = jittered_block()
    pts = evaluation_points()
    b = np.array([100.0, -50.0, 30.0])
    M0 = mls_shape_functions(pts, X, H)
    M1 = mls_shape_functions(pts + b, X + b, H)
    assert (M0.indices == M1.indices).all()
    assert np.abs(M0.data - M1.data).max() <= 1e-9


def test_coplanar_neighbours_raise_mls_error_naming_the_point_and_its_neighbour_count():
    # A single layer of particles: every neighbourhood is coplanar, A(x) has rank 3. Three good
    # points sit inside a 3D block far above the layer, the fourth (index 3) just above it.
    layer = lattice((6, 6, 1), (0.0, 0.0, 0.0), S)
    up = np.array([0.0, 0.0, 20 * S])
    X = np.vstack([jittered_block() + up, layer])
    bad = np.array([1.5 * S, 2.5 * S, 0.8 * S])
    pts = np.vstack([evaluation_points()[:3] + up, bad])
    with pytest.raises(MLSError) as info:
        mls_shape_functions(pts, X, H)
    err = info.value
    assert err.point_index == 3
    np.testing.assert_array_equal(err.point, bad)
    assert err.neighbour_count == brute_neighbour_count(bad, layer, H, "cubic_spline")
    assert err.neighbour_count >= 4  # enough particles, but all in one plane
    assert err.rcond < 1e-12
    assert isinstance(err, ValueError)
    assert "point 3" in str(err) and f"{err.neighbour_count} particle neighbour" in str(err)


def test_point_with_fewer_than_four_neighbours_raises_mls_error_with_the_count():
    X = np.array([[0.0, 0.0, 0.0], [S, 0.0, 0.0], [0.0, S, 0.0], [10 * S, 10 * S, 10 * S]])
    with pytest.raises(MLSError) as info:
        mls_shape_functions(np.array([[0.3 * S, 0.3 * S, 0.3 * S]]), X, H)
    assert info.value.neighbour_count == 3
    assert "fewer than the 4" in str(info.value)


def test_point_outside_every_support_raises_mls_error_with_zero_neighbours():
    with pytest.raises(MLSError) as info:
        mls_shape_functions(np.array([[1.0, 1.0, 1.0]]), jittered_block(), H)
    assert info.value.neighbour_count == 0


@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_mls_gradients_reproduce_the_gradient_of_linear_fields_and_sum_to_zero(kernel):
    # Differentiating sum_j M_j = 1 and sum_j M_j X_j = x: sum_j dM_j = 0 and
    # sum_j dM_j X_j = I at every regular point, one-sided neighbourhoods included.
    X = jittered_block()
    pts = evaluation_points()
    _, grads = mls_shape_functions(pts, X, H, kernel, gradients=True)
    rng = np.random.default_rng(5)
    G = rng.normal(size=(3, 3)) / S
    c = rng.normal(size=3)
    u = X @ G.T + c
    for k in range(3):
        scale = abs(grads[k]).sum(axis=1).max()  # the size of the terms that cancel
        assert np.abs(grads[k] @ np.ones(len(X))).max() <= 1e-13 * scale
        assert np.abs(grads[k] @ u - G[:, k]).max() <= 1e-12 * np.abs(G).max()


def test_mls_gradients_are_the_derivatives_of_the_shape_functions():
    # central differences of M_j(x) with step 1e-4 h: truncation ~ (1e-4)^2 of the second
    # derivative scale, round-off ~ eps / 1e-4; both far below 1e-6 of max |dM|
    X = jittered_block()
    pts = evaluation_points()[:80]
    _, grads = mls_shape_functions(pts, X, H, "cubic_spline", gradients=True)
    step = 1e-4 * H
    for k in range(3):
        e = np.zeros(3)
        e[k] = step
        fd = (mls_shape_functions(pts + e, X, H) - mls_shape_functions(pts - e, X, H)) / (2 * step)
        assert abs(fd - grads[k]).max() <= 1e-6 * abs(grads[k]).max()


def test_mls_gradients_share_the_sparsity_of_the_values():
    X = jittered_block()
    pts = evaluation_points()[:50]
    M, grads = mls_shape_functions(pts, X, H, gradients=True)
    for g in grads:
        assert np.array_equal(g.indptr, M.indptr) and np.array_equal(g.indices, M.indices)
