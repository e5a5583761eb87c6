"""Contact rows: the KD-tree narrow phase reproduces the all-pairs rows near contact."""
import numpy as np
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.model import contact as C


def test_kd_tree_rows_equal_all_pairs_rows_near_the_contact():
    mat = sc.Material(E=1e3, nu=0.3, rho=1.0)
    a = sc.ElasticBody(MeshTri.init_circle(5).scaled(0.5), mat)
    b = sc.ElasticBody(MeshTri.init_circle(5).scaled(0.5).translated((1.0005, 0.13)), mat)
    c = sc.Contact(a, b)
    assert c.check_vertices.size * c.segments.shape[1] > C.DENSE_PAIRS     # the KD path runs
    poses = (a.com, 0.0), (b.com, 0.1)
    dense, kd = C.elastic_rows(c, *poses), C.elastic_rows(c, *poses, reach=0.05)
    assert kd.size < dense.size                                  # far check points left out
    near = dense.G0 > -0.05
    assert near.sum() >= 5
    ref = {j: (g, e0, e1, x) for j, g, e0, e1, x in
           zip(dense.check, dense.G0, dense.entries[1][1], dense.entries[2][1], dense.entries[2][2])}
    got = {j: (g, e0, e1, x) for j, g, e0, e1, x in
           zip(kd.check, kd.G0, kd.entries[1][1], kd.entries[2][1], kd.entries[2][2])}
    for j in dense.check[near]:
        assert j in got and np.allclose(got[j], ref[j], rtol=0, atol=1e-14)
