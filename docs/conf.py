"""Sphinx configuration: the API reference from the docstrings, the gallery from examples/.

Build (warnings are errors, as in CI)::

    OMP_NUM_THREADS=1 sphinx-build -W --keep-going -b html docs docs/_build/html

The reference is generated from ``skfem_contact.__all__`` (and the ``__all__``
of every module listed there, such as ``skfem_contact.lcp``) by the
``public-api`` directive below, so objects are named by their public,
top-level names and a module moved inside the package does not move its page.
"""
import dataclasses
import inspect
import os
import types
from importlib import import_module

from docutils.parsers.rst import Directive
from sphinx.util.parsing import nested_parse_to_nodes

import skfem_contact

# the examples run on one BLAS thread, as the tests do: more only fight over CI's two cores
os.environ.setdefault("OMP_NUM_THREADS", "1")

project = "skfem-contact"
author = "skfem-contact contributors"
copyright = "2026, " + author
release = skfem_contact.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "numpydoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]

autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": True}
autodoc_typehints = "none"            # the numpy-style docstrings carry types and units
numpydoc_show_class_members = False       # autodoc lists the members; no autosummary stubs
numpydoc_attributes_as_param_list = True   # "Attributes" like "Parameters", not as targets
numpydoc_xref_param_type = False

myst_heading_anchors = 3

html_theme = "pydata_sphinx_theme"
html_title = f"skfem-contact {release}"
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2}

sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    # every example is executed (19 s of example time in all, measured on one core): the
    # gallery shows what each script prints and plots, and a broken example fails the build
    "filename_pattern": r".*\.py$",
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "download_all_examples": False,
}


class PublicAPI(Directive):
    """``.. public-api:: module``: autodoc entries for every name in ``module.__all__``.

    Entries are grouped by kind (classes, functions, errors, warnings, data) in
    ``__all__`` order, each under its public name ``module.name``. A module in
    ``__all__`` gets a subsection of its own, documented the same way.
    """

    required_arguments = 1
    KINDS = [("Classes", "autoclass"), ("Functions", "autofunction"),
             ("Errors", "autoexception"), ("Warnings", "autoexception"), ("Constants", "autodata")]

    def run(self):
        name = self.arguments[0]
        return nested_parse_to_nodes(self.state, "\n".join(self.lines(name, import_module(name), "-")),
                                     allow_section_headings=True)

    @staticmethod
    def options(obj):
        """Bases other than ``object`` (``ElasticBody``, ``LCPError``) are shown; a
        dataclass's fields are described once, by the "Attributes" of its docstring."""
        out = []
        if inspect.isclass(obj) and obj.__bases__ != (object,):
            out.append("   :show-inheritance:")
        if dataclasses.is_dataclass(obj):
            out.append("   :exclude-members: " + ", ".join(f.name for f in dataclasses.fields(obj)))
        return out + [""]

    @classmethod
    def lines(cls, public, module, underline):
        """RST for ``module`` under its public dotted name ``public`` (not ``module.__name__``,
        which says where the code lives today)."""
        groups = {title: [] for title, _ in cls.KINDS}
        submodules = []
        for name in module.__all__:
            obj = getattr(module, name)
            if isinstance(obj, types.ModuleType):
                submodules.append((name, obj))
            elif inspect.isclass(obj) and issubclass(obj, Warning):
                groups["Warnings"].append(name)
            elif inspect.isclass(obj) and issubclass(obj, BaseException):
                groups["Errors"].append(name)
            elif inspect.isclass(obj):
                groups["Classes"].append(name)
            elif callable(obj):
                groups["Functions"].append(name)
            else:
                groups["Constants"].append(name)
        out = []
        for title, directive in cls.KINDS:
            if groups[title]:
                out += [title, underline * len(title), ""]
                for name in groups[title]:
                    out += [f".. {directive}:: {public}.{name}"] + cls.options(getattr(module, name))
        for name, sub in submodules:
            title = f"``{public}.{name}``"
            out += [title, underline * len(title), "", f".. py:module:: {public}.{name}", ""]
            out += (inspect.getdoc(sub) or "").splitlines() + [""]
            out += cls.lines(f"{public}.{name}", sub, "~")
        return out


def _drop_type_docstring(app, what, name, obj, options, lines):
    """A constant without a doc comment would show its type's docstring (``str``'s)."""
    if what == "data" and lines and inspect.getdoc(type(obj)) == "\n".join(lines).strip():
        lines.clear()


def setup(app):
    app.add_directive("public-api", PublicAPI)
    app.connect("autodoc-process-docstring", _drop_type_docstring, priority=100)  # before numpydoc
