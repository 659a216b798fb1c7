"""The h1 coupling form (Guidault & Belytschko 2007): what is particular to it.

C(lambda, u) = int_Vg (lambda . u + l^2 grad lambda : grad u) dV0. Same small model as
tests/unit/test_arlequin_operators.py (FE bar [0, 3] with 0.5 elements, SPH bar [2, 5] at
spacing 0.25, overlap [2, 3]), whose property tests on the distorted model (row sums, linear
fields, no correction of consistent accelerations, momentum, projection, power, determinism)
run with both forms.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.unit.test_arlequin_operators import DT, constraint, model, random_state, roundoff_scale

ELL = 0.5  # the element size of the model


@pytest.fixture(scope="module")
def plain_l2():
    return model()


def test_h1_fe_operator_is_the_mass_matrix_plus_l_squared_times_the_laplacian(plain_l2):
    # L_FE(h1) - L_FE(l2) = l^2 int grad N_a . grad N_b: symmetric, positive semi-definite,
    # null on constants (a plain-mesh build gives the l2 part; compare on the plain mesh)
    c_h1, d = model(operator="h1", length=ELL)
    c_l2, _ = plain_l2
    K = (c_h1.L_fe - c_l2.L_fe)[:, c_h1.fe_nodes].toarray() / ELL**2
    assert np.abs(K - K.T).max() <= 1e-14 * np.abs(K).max()
    assert np.abs(K @ np.ones(K.shape[1])).max() <= 1e-14 * np.abs(K).max()
    ev = np.linalg.eigvalsh(0.5 * (K + K.T))
    assert ev.min() >= -1e-13 * ev.max()
    # int grad N_a . grad x = int dN_a/dx = 0 for a node inside the overlap (its N_a vanishes on
    # the overlap's boundary): the node (2.5, 0.5, 0.5)
    X = d["fe_X"][c_h1.fe_nodes]
    inner = np.flatnonzero(np.all(np.isclose(X, [2.5, 0.5, 0.5]), axis=1))
    assert inner.size == 1
    assert abs((K @ X[:, 0])[inner[0]]) <= 1e-13 * np.abs(K).max()
    assert np.abs(K @ X[:, 0]).max() > 0.1 * np.abs(K).max()  # boundary rows are not zero


def test_h1_length_to_zero_recovers_the_l2_operators(plain_l2):
    c_l2, _ = plain_l2
    c_h1, _ = model(operator="h1", length=1e-7)
    for a, b in ((c_h1.L_fe, c_l2.L_fe), (c_h1.L_sph, c_l2.L_sph)):
        assert abs(a - b).max() <= 1e-12 * abs(b).max()


def test_h1_default_length_is_the_overlap_element_size():
    c, _ = model(operator="h1")
    assert c.operator == "h1" and c.length == pytest.approx(0.5, rel=1e-12)


def test_length_without_h1_is_refused():
    with pytest.raises(ValueError, match="length"):
        model(length=0.5)


def test_h1_with_fixed_components_meets_the_constraint_and_leaves_them_unmoved():
    c, d = model(
        operator="h1",
        fixed_fe=lambda X: np.isclose(X[:, [0]], 2.0) & np.array([True, False, True]),
        fixed_sph=lambda X: (X[:, [1]] < 0.2) & np.array([False, True, False]),
    )
    a_fe, a_sph, v_fe, v_sph = random_state(d, seed=9)
    a0_fe, a0_sph = a_fe.copy(), a_sph.copy()
    c.correct(a_fe, a_sph, v_fe, v_sph, DT)
    assert np.array_equal(a_fe[d["ff"]], a0_fe[d["ff"]]) and np.array_equal(a_sph[d["fs"]], a0_sph[d["fs"]])
    w_fe, w_sph = v_fe + DT * a_fe, v_sph + DT * a_sph
    assert np.abs(constraint(c, w_fe, w_sph)).max() <= 1e-13 * roundoff_scale(c, w_fe, w_sph)
