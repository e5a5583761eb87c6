"""Stored and derived results: the nodal stress through skfem's projection, appended checkpoints."""
import dataclasses
import os

import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact import io, paper
from skfem_contact.meshes import bar

SOFT = sc.Material(E=1000.0, nu=0.3, rho=1.0)


# ------------------------------------------------------- stress projection
def _rectangle(kind, r0=0.0):
    """A 2 x 1 rectangle of quadratic elements (straight edges: an affine map per cell)."""
    xs, ys = np.linspace(r0, r0 + 2.0, 5), np.linspace(0.0, 1.0, 3)
    lin = skfem.MeshTri1.init_tensor(xs, ys) if kind == "T2" else bar(2.0, 1.0, 4, 2, origin=(r0, 0.0))
    return (skfem.MeshTri2 if kind == "T2" else skfem.MeshQuad2).from_mesh(lin)


def _at_rest_with(body, u):
    """A result of ``body`` at rest whose last snapshot has the displacement ``u`` (2, n)."""
    res = sc.simulate(sc.Scene([body]), dt=1e-2, t_end=2e-2, fields_every=1)
    snap = dict(res.fields[-1], displacement=[u])
    return dataclasses.replace(res, fields=res.fields[:-1] + [snap])


# (u_x, u_y) and its strain (e_xx, e_yy, e_xy) at (x, y): a displacement in the element
# space whose stress lies in it too, not affine (a row-sum lumped projection fails on each)
FIELDS = {
    "T2": (lambda x, y: (x**2, 2 * x * y), lambda x, y: (2 * x, 2 * x, y)),
    "Q2": (lambda x, y: (x**2 * y, 2 * x * y**2), lambda x, y: (2 * x * y, 4 * x * y, 0.5 * x**2 + y**2)),
    "axi": (lambda r, z: (r**2, 0.0 * r), lambda r, z: (2 * r, 0.0 * r, 0.0 * r)),
}


@pytest.mark.parametrize("kind,model", [("T2", "plane_strain"), ("Q2", "plane_stress"),
                                        ("T2", "axisymmetric")])
def test_a_stress_in_the_element_space_is_reproduced_at_every_node(kind, model):
    """The L2 projection of a field of the space is that field: the nodal stress must
    equal the exact stress at every node (axisymmetric: the hoop strain is ``u_r / r``)."""
    axi = model == "axisymmetric"
    mesh = _rectangle(kind, r0=0.5 if axi else 0.0)
    body = sc.ElasticBody(mesh, SOFT, model=model, thickness=None if axi else 1.0)
    field, strain = FIELDS["axi" if axi else kind]
    x, y = mesh.p
    a = 1e-3
    s = io.nodal_stress(_at_rest_with(body, a * np.vstack(field(x, y))), -1, 0)
    exx, eyy, exy = (a * e for e in strain(x, y))
    ezz = a * field(x, y)[0] / x if axi else 0.0 * x
    lam, mu = SOFT.lame(model)
    tr = exx + eyy + ezz
    exact = dict(xx=lam * tr + 2 * mu * exx, yy=lam * tr + 2 * mu * eyy, xy=2 * mu * exy,
                 zz=0.0 * x if model == "plane_stress" else lam * tr + 2 * mu * ezz)
    scale = np.abs(exact["xx"]).max()
    assert scale > 0.0 and np.ptp(exact["xx"]) > 0.5 * scale      # really not constant
    for key, ref in exact.items():
        assert np.abs(s[key] - ref).max() <= 1e-10 * scale, key
