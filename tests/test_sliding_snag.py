"""A block sliding with friction on a slab does not snag on the slab's nodes (a new user's trial).

The slab's node just ahead of the block's leading corner faced the block's front face along
the slab's own surface: its second-pass row, tangent to the slab there, turned its normal
force horizontal (9-13 times the block's weight for a step) and the block stopped after
35.8 mm where rigid theory, ``v0^2 / (2 mu g)``, gives 42.47 mm. That corner passing over
the slab is the first pass's row: the tangent row is dropped.
"""
import numpy as np
import pytest
from skfem import MeshQuad

import skfem_contact as sc

G, MU, V0, DT = 9.81, 0.3, 0.5, 5e-4
MAT = sc.Material(E=1e7, nu=0.3, rho=1000.0)


def _slide(nx, friction=MU, passes=2, damping=1e-3):
    block = sc.ElasticBody(MeshQuad.init_tensor(np.linspace(0.0, 0.1, 11), np.linspace(0.0, 0.05, 6)),
                           MAT, velocity=(V0, 0.0), damping=(0.0, damping))
    slab = sc.ElasticBody(MeshQuad.init_tensor(np.linspace(-0.1, 0.3, nx + 1), np.linspace(-0.04, 0.0, 3))
                          .with_boundaries({"bottom": lambda x: x[1] < -0.04 + 1e-9}), MAT,
                          supports={"bottom": "xy"}, damping=(0.0, damping))
    scene = sc.Scene([block, slab], [sc.Contact(block, slab, friction=friction, passes=passes)],
                     gravity=(0.0, -G))
    return block, sc.simulate(scene, dt=DT, t_end=0.2)


@pytest.mark.parametrize("nx", [40, 28], ids=["node-matched", "unequal"])
def test_a_sliding_block_stops_where_rigid_theory_says(nx):
    block, res = _slide(nx)
    v = res.com_velocity[:, 0, 0]
    stop = int(np.flatnonzero(v < 1e-3 * V0)[0])
    slide = res.com_position[stop, 0, 0] - res.com_position[0, 0, 0]
    assert slide == pytest.approx(V0**2 / (2 * MU * G), rel=2e-3)        # 42.47 mm
    assert res.t[stop] == pytest.approx(V0 / (MU * G), abs=2 * DT)
    # no step pushes harder than the weight's swing: the snag read 13 m g
    assert res.contact_force[:, 0].max() <= 1.5 * block.mass_total * G


def test_frictionless_the_block_keeps_its_momentum():
    """Undamped and frictionless nothing acts along x on the block but the snag: it lost
    1.1e-3 N s in one step; now the rows' round-off."""
    block, res = _slide(40, friction=0.0, damping=0.0)
    p = res.momentum[:, 0, 0]
    assert np.abs(np.diff(p)).max() <= 1e-5 * block.mass_total * V0
