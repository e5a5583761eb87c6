"""skfem_contact: dynamic contact of elastic bodies, frictionless or with Coulomb friction, for scikit-fem.

Implements Huh & Kwak (1991), "Constrained variational approach for dynamic
analysis of elastic contact problems", Finite Elements in Analysis and Design
10:125-136: a floating frame with mean-axis constraints, check-point gaps
linearised per step, a quadratic time element with velocity jumps, and a
linear complementarity problem per step solved as convex QPs (qpsolvers) and
cross-checked against our own Lemke.
"""
from . import lcp
from .model.bodies import ElasticBody, RigidBody
from .model.contact import Contact
from .errors import (CourantWarning, LCPError, LockingWarning, NonFiniteStep, RayTermination,
                     SimulationError, SkfemContactError, SkfemContactWarning, SolverNotFound,
                     StabilityError, SurfaceWarning, TimeGridWarning)
from .model.materials import AnisotropicMaterial, Material
from .model.obstacles import ImplicitSurface, RigidCylinder, RigidDisk, RigidPlane, RigidSphere
from .dynamics.result import Result, load
from .model.scene import Scene
from .dynamics.simulate import evolve, prepare, simulate
from .dynamics.timestep import TimeElement

__all__ = ["Material", "AnisotropicMaterial", "ElasticBody", "RigidBody", "Contact", "RigidPlane", "RigidDisk", "RigidSphere", "RigidCylinder", "ImplicitSurface", "Scene", "simulate", "evolve", "prepare",
           "Result", "load", "TimeElement", "lcp", "LCPError", "NonFiniteStep", "RayTermination", "SimulationError",
           "SkfemContactError", "SolverNotFound", "StabilityError", "SkfemContactWarning", "TimeGridWarning",
           "CourantWarning", "LockingWarning", "SurfaceWarning"]

from importlib import metadata as _metadata

try:  # pyproject.toml's version is the one source; it reaches us through the installed metadata
    __version__ = _metadata.version("skfem-contact")
except _metadata.PackageNotFoundError:                # a source tree that was never installed
    __version__ = "0+unknown"
