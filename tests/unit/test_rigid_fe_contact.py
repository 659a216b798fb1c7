"""Penalty contact of a rigid body on the nodes of an FE part (arlequin/contact/penalty.py).

The ball of tests/unit/test_rigid_contact.py (steel, radius 2 mm, 1 m/s) on a soft elastic FE
block of 1 mm hexahedra instead of SPH particles: the same node-to-surface penalty on the nodes.
Momentum of body plus block is exact, the ball comes back up slower than it came, and kinetic +
strain + hourglass + contact energy stays constant; on hexahedra and on tetrahedra (tet4, the
same box split in 6 per cube: the contact is on the nodes, whichever the element).
"""

from __future__ import annotations

import numpy as np
import pytest

from arlequin.stepping.solver import Observer
from tests.unit.impact_scene import run_observed
from tests.unit.test_rigid_contact import BALL

#: the SPH block of BALL replaced by an FE block of the same size, 1 mm hexahedra
BALL_ON_FE = BALL.replace(
    """    kind: sph
    material: soft
    region: {box: {min: ["-5 mm", "-5 mm", "0 mm"], max: ["5 mm", "5 mm", "10 mm"]}}
    spacing: 1 mm
    viscosity: {linear: 0, quadratic: 0}   # a purely elastic (conservative) impact
""", """    kind: fe
    material: soft
    mesh: {box: {min: ["-5 mm", "-5 mm", "0 mm"], max: ["5 mm", "5 mm", "10 mm"], cells: [10, 10, 10]}}
    element: hex8_full
""")


class _Rows(Observer):
    def __init__(self):
        self.rows = []

    def sample(self, step, t, model, bal, dt):
        zb = model.zones[0]
        self.rows.append([t, bal.total, bal.contact, *bal.momentum, zb.v[0, 2] + 0.5 * dt * zb.a[0, 2]])


@pytest.mark.parametrize("element", ["hex8_full", "tet4"])
def test_a_rigid_ball_bounces_off_an_fe_block_with_exact_momentum_and_a_closed_balance(tmp_path, element):
    assert "kind: fe" in BALL_ON_FE and "kind: sph" not in BALL_ON_FE
    model, r = run_observed(_Rows(), BALL_ON_FE.replace("element: hex8_full", f"element: {element}"), tmp_path)
    assert model.contacts[0].target == 1 and model.zones[1].kind == "fe"
    p0 = model.zones[0].mass[0] * -1.0
    assert r[:, 2].max() > 0.0  # the ball touched the nodes
    assert np.max(np.abs(r[:, 5] - p0)) < 1e-12 * abs(p0)
    assert np.max(np.abs(r[:, 3:5])) < 1e-15 * abs(p0)
    e0 = r[0, 1]
    error = np.max(np.abs(r[:, 1] - e0)) / e0
    print(f"energy error {error:.2e}, final ball velocity {r[-1, 6]:.3f} m/s")
    assert error < 5e-4  # measured 1.7e-4 (hex8_full), 2.2e-4 (tet4) at safety 0.9
    assert model.contacts[0].energy == 0.0 and 0.0 < r[-1, 6] <= 1.0  # separated, moving up
