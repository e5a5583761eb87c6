"""A spin on a body without a turning frame (``rotation=False``) is warned of, not silent."""
import numpy as np
import pytest
from skfem import MeshQuad

import skfem_contact as sc


def test_a_spin_without_a_turning_frame_warns():
    """``rotation=False`` with a spin: the spin enters the linear deformation as a linearised
    turn, which stretches the body as it turns (a new user's trial: a block's diagonal
    from 0.447 to 0.632 m in 1 s at 1 rad/s, no strain energy). Warned of, not silent;
    ``"auto"`` turns the frame on and keeps the diagonal."""
    mesh = MeshQuad.init_tensor(np.linspace(0, 0.4, 9), np.linspace(0, 0.2, 5))
    mat = sc.Material(E=1e5, nu=0.3, rho=100.0)
    with pytest.warns(sc.errors.SkfemContactWarning, match="rotation=False"):
        sc.ElasticBody(mesh, mat, rotation=False, angular_velocity=1.0)
    body = sc.ElasticBody(mesh, mat, angular_velocity=1.0)
    res = sc.simulate(sc.Scene([body]), dt=1e-2, t_end=1.0, fields_every=100)
    x = mesh.p + res.fields[-1]["displacement"][0]
    diag = np.linalg.norm(mesh.p[:, 0] - mesh.p[:, -1])
    assert abs(np.linalg.norm(x[:, 0] - x[:, -1]) - diag) <= 1e-6 * diag
