"""The package's exceptions, one line each (qpsolvers style)."""


class SkfemContactError(Exception):
    """Base class of every error raised by skfem_contact."""


class LCPError(SkfemContactError):
    """A complementarity solver found no acceptable solution."""


class RayTermination(LCPError):
    """Lemke's method ended on a secondary ray: the LCP has no solution it can reach."""


class SolverNotFound(LCPError, ValueError):
    """The requested LCP/QP backend is not installed or unknown (a bad argument, so a ``ValueError`` too)."""


class NonFiniteStep(SkfemContactError):
    """A step produced NaN or inf in the state (the scene's data or loads went non-finite)."""


class StabilityError(SkfemContactError, ValueError):
    """The time step violates the stability limit of a conditionally stable (beta, gamma).

    Also a ``ValueError``: a ``dt`` refused up front, like every other bad argument."""


class SimulationError(SkfemContactError):
    """A step could not be completed; ``.result`` holds everything computed before it."""

    def __init__(self, message, result=None):
        super().__init__(message)
        self.result = result


class SkfemContactWarning(UserWarning):
    """Base class of every warning issued by skfem_contact (filter them all with it)."""


class TimeGridWarning(SkfemContactWarning):
    """``t_end`` is not a whole number of steps: the run ends at the next step, ``n dt``."""


class CourantWarning(SkfemContactWarning):
    """The Courant number ``c_d dt / h_min`` is far above 1: waves are resolved poorly."""


class LockingWarning(SkfemContactWarning):
    """Nearly incompressible material on linear elements: volumetric locking stiffens the body."""


class SurfaceWarning(SkfemContactWarning):
    """A check point came behind a partial contact surface through facets not in it."""
