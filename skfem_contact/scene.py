"""Scene: bodies, contacts and loads; decides which effects exist, and why."""
import numpy as np
from scipy.spatial import cKDTree

from .bodies import ElasticBody, _vector2
from .contact import Contact, elastic_rows


def _mirror_symmetric(points, center, axis, tol):
    """True if ``points`` (2, n) are symmetric about the line ``center + s*axis``."""
    rel = points - center[:, None]
    along = axis @ rel
    across = np.array([-axis[1], axis[0]]) @ rel
    mirrored = center[:, None] + np.outer(axis, along) - np.outer([-axis[1], axis[0]], across)
    dist, _ = cKDTree(points.T).query(mirrored.T)
    return bool(np.all(dist <= tol))


class Scene:
    """Bodies, the contacts between them, and global loads.

    Parameters
    ----------
    bodies : sequence of ElasticBody
    contacts : sequence of Contact
    gravity : (2,) float, optional
        Gravitational acceleration, m/s^2, acting on every body.

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.meshes import bar
    >>> steel = sc.Material(E=0.206e12, nu=0.0, rho=0.785e4)
    >>> b1 = sc.ElasticBody(bar(0.08, 0.01, 4), steel, model="plane_stress",
    ...                     thickness=0.02, velocity=(0.01, 0.0))
    >>> b2 = sc.ElasticBody(bar(0.16, 0.01, 8, origin=(0.08, 0.0)), steel,
    ...                     model="plane_stress", thickness=0.02)
    >>> scene = sc.Scene([b1, b2], contacts=[sc.Contact(b1, b2, "right", "left")])
    >>> scene.rigid_labels()
    [('x', 'y'), ('x', 'y')]
    """

    def __init__(self, bodies, contacts=(), gravity=None):
        self.bodies = list(bodies)
        if not self.bodies:
            raise ValueError("bodies must hold at least one body")
        for b in self.bodies:
            if not isinstance(b, ElasticBody):
                raise ValueError(f"bodies: expected ElasticBody, got {type(b)}")
        if len({id(b) for b in self.bodies}) != len(self.bodies):
            raise ValueError("bodies: the same body is listed twice")
        self.contacts = list(contacts)
        for c in self.contacts:
            if not isinstance(c, Contact):
                raise ValueError(f"contacts: expected Contact, got {type(c)}")
            for body in (c.a,) + ((c.b,) if c.elastic_target else ()):
                if all(body is not b for b in self.bodies):
                    raise ValueError("contacts: a contact names a body that is not in bodies")
        self.gravity = None if gravity is None else _vector2("gravity", gravity)

    def index(self, body):
        return next(i for i, b in enumerate(self.bodies) if b is body)

    def initial_poses(self):
        """List of ``(X_G, theta)`` at t = 0: the reference COM and zero rotation."""
        return [(b.com.copy(), 0.0) for b in self.bodies]

    # -- effects -----------------------------------------------------------
    def _initial_rows(self):
        poses = self.initial_poses()
        for c in self.contacts:
            if c.elastic_target:
                yield c, elastic_rows(c, poses[self.index(c.a)], poses[self.index(c.b)])
            else:
                yield c, c.b.rows(c, poses[self.index(c.a)], 0.0)

    def _collinear_line(self):
        """``(point, axis)`` of a line that carries every COM, velocity, load and
        contact normal, about which every body and every contact point is
        mirror-symmetric; None if there is none. Such a scene cannot make torque."""
        vecs = [b.velocity for b in self.bodies]
        vecs += [b.body_force for b in self.bodies if b.body_force is not None]
        vecs += [t for b in self.bodies for t in b.tractions.values()]
        vecs += [self.gravity] if self.gravity is not None else []
        rows = list(self._initial_rows())
        vecs += [n for _, r in rows for n in r.normal]
        vecs = [v for v in vecs if np.linalg.norm(v) > 0.0]
        if not vecs:
            return None
        axis = vecs[0] / np.linalg.norm(vecs[0])
        perp = np.array([-axis[1], axis[0]])
        if any(abs(perp @ v) > 1e-12 * np.linalg.norm(v) for v in vecs):
            return None
        point = self.bodies[0].com
        size = max(b.size for b in self.bodies)
        if any(abs(perp @ (b.com - point)) > 1e-9 * size for b in self.bodies):
            return None
        points = [b.mesh.p for b in self.bodies if not b.supported]
        points += [c.a.mesh.p[:, c.check_vertices[r.check]] for c, r in rows]
        if all(_mirror_symmetric(p, point, axis, 1e-9 * size) for p in points):
            return point, axis
        return None

    def rotation_reason(self, body):
        """``(on, why)``: whether ``body`` carries a rotational rigid DOF."""
        if body.supported:
            return False, "supported: no rigid part"
        if body.model == "axisymmetric":
            return False, "axisymmetric: rigid motion along the axis only"
        if body.rotation != "auto":
            return bool(body.rotation), f"rotation={body.rotation} set by the user"
        if body.angular_velocity != 0.0:
            return True, "initial spin"
        if self._collinear_line() is not None:
            return False, ("collinear scene: COMs, velocities, loads and contact normals share "
                           "one line and everything is mirror-symmetric about it: no torque")
        return True, "off-axis forces can act"

    def rigid_labels(self):
        """Per body, the rigid DOFs of its floating frame."""
        return [b.rigid_labels(self.rotation_reason(b)[0]) for b in self.bodies]

    def effects(self):
        """Which effects the scene calls for, and why, per body and overall."""
        out = {"bodies": []}
        for b in self.bodies:
            on, why = self.rotation_reason(b)
            out["bodies"].append({
                "name": b.name or repr(b), "deformation": True,
                "rigid": list(b.rigid_labels(on)), "rotation": on, "rotation_why": why,
                "mean_axis": not b.supported,
                "loads": b.body_force is not None or bool(b.tractions) or self.gravity is not None,
                "damping": any(b.damping),
            })
        out["contact"] = bool(self.contacts)
        return out
