"""The mesh builders at the package's front door: ``from skfem_contact.meshes import bar``.

The builders live in :mod:`skfem_contact.model.meshes`; this module only names
them, so scripts written against the first layout (and the peer comparison
``../shared/peers/vs_kratos.py``) keep working.
"""
from .model.meshes import __all__, bar, half_disk, half_disk_paper, mesh_quality, node_count_within, quadratic  # noqa: F401
