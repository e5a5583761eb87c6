"""Bad input gets a clear ValueError that names the argument, before any work starts."""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.model.meshes import bar
from skfem_contact.apps.paper import bar_scene

STEEL = dict(E=0.206e12, nu=0.0, rho=0.785e4)


@pytest.mark.parametrize("kw,name", [(dict(E=0.0), "E"), (dict(E=-1.0), "E"), (dict(nu=0.5), "nu"),
                                     (dict(nu=-1.0), "nu"), (dict(rho=0.0), "rho"),
                                     (dict(E=np.nan), "E")])
def test_material(kw, name):
    with pytest.raises(ValueError, match=rf"^{name} "):
        sc.Material(**{**STEEL, **kw})


def _body(**kw):
    return sc.ElasticBody(bar(0.08, 0.01, 4), sc.Material(**STEEL), model=kw.pop("model", "plane_stress"), **kw)


@pytest.mark.parametrize("kw,name", [(dict(thickness=0.0), "thickness"), (dict(thickness=-2.0), "thickness"),
                                     (dict(model="3d"), "model"), (dict(velocity=(np.nan, 0.0)), "velocity"),
                                     (dict(velocity=(1.0,)), "velocity"), (dict(mass="diagonal"), "mass"),
                                     (dict(supports={"nowhere": "xy"}), "supports"),
                                     (dict(rotation="sometimes"), "rotation")])
def test_body(kw, name):
    with pytest.raises(ValueError, match=name):
        _body(**kw)


def test_unknown_boundary_name_in_contact():
    a, b = _body(), sc.ElasticBody(bar(0.1, 0.01, 4, origin=(0.08, 0.0)), sc.Material(**STEEL))
    with pytest.raises(ValueError, match="surface_a.*'rigth'"):
        sc.Contact(a, b, surface_a="rigth", surface_b="left")
    with pytest.raises(ValueError, match="surface_b"):
        sc.Contact(a, b, surface_a="right", surface_b="lft")


@pytest.mark.parametrize("kw,name", [(dict(dt=0.0), "dt"), (dict(dt=-1e-6), "dt"),
                                     (dict(t_end=0.0), "t_end"), (dict(t_end=np.inf), "t_end"),
                                     (dict(solver="nosuch"), "solver"), (dict(tol=0.0), "tol")])
def test_simulate(kw, name):
    args = {**dict(dt=2e-6, t_end=1e-4), **kw}
    with pytest.raises(ValueError, match=name):
        sc.simulate(bar_scene(4), **args)


def test_overlapping_bodies_are_refused():
    a = _body()
    b = sc.ElasticBody(bar(0.1, 0.01, 4, origin=(0.079, 0.0)), sc.Material(**STEEL),
                       model="plane_stress")
    scene = sc.Scene([a, b], contacts=[sc.Contact(a, b, "right", "left")])
    with pytest.raises(ValueError, match="overlap"):
        sc.simulate(scene, dt=2e-6, t_end=1e-5)


def test_round_off_touching_is_accepted():
    a = _body()
    b = sc.ElasticBody(bar(0.1, 0.01, 4, origin=(0.08 * (1 - 1e-15), 0.0)), sc.Material(**STEEL),
                       model="plane_stress")
    scene = sc.Scene([a, b], contacts=[sc.Contact(a, b, "right", "left")])
    sc.simulate(scene, dt=2e-6, t_end=4e-6)


def test_new_user_traps_get_a_hint():
    """A misspelt solver is answered with the near one; a mesh from MeshTri2.from_mesh,
    which drops the boundary names, is answered with the function that keeps them."""
    from skfem import MeshTri, MeshTri2
    from skfem_contact.lcp import check_solver
    with pytest.raises(ValueError, match="Did you mean 'daqp'"):
        check_solver("dqap")
    mesh = MeshTri.init_tensor([0.0, 1.0], [0.0, 1.0]).with_boundaries(
        {"bottom": lambda x: x[1] == 0.0})
    body = sc.ElasticBody(MeshTri2.from_mesh(mesh), sc.Material(E=1.0, nu=0.3, rho=1.0))
    with pytest.raises(ValueError, match="meshes.quadratic"):
        sc.Contact(body, sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0)), surface_a="bottom")
