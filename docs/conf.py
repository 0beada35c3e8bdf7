"""Sphinx configuration of kb-expect's reference documentation.

Build it (offline; warnings are errors, as ``.ci/run`` and ``tests/docs`` build it)::

    .venv/bin/sphinx-build -W --keep-going -b html docs docs/_build/html

The API pages (``docs/api``) are autodoc over the installed package, so the package and
its extras must be importable (``pip install -e '.[all,dev]'``). Docstrings are numpydoc
style, read by :mod:`sphinx.ext.napoleon`. The pages written in Markdown (the architecture,
the tutorial, the interface additions) go through MyST.

Links to other projects' documentation (Python, numpy, networkx) need the network, so they
are off unless ``KB_EXPECT_DOCS_INTERSPHINX=1`` is set.
"""

from __future__ import annotations

import os

from kb_expect import __version__

project = "kb-expect"
author = "kb-expect developers"
copyright = "kb-expect developers"
version = release = __version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]

# --- autodoc -------------------------------------------------------------------------------
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    "member-order": "bysource",
}
# Type hints go into the parameter lists, where the numpydoc text already names each one.
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autodoc_preserve_defaults = True
# autosummary only draws the tables of the public names; it writes no stub pages.
autosummary_generate = False

# --- napoleon: numpydoc sections ----------------------------------------------------------
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_include_init_with_doc = False
# "Attributes" become :ivar: fields, so a dataclass field autodoc also lists is not
# described twice.
napoleon_use_ivar = True
napoleon_use_rtype = False
napoleon_preprocess_types = False

# --- MyST ---------------------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# --- HTML ---------------------------------------------------------------------------------
html_theme = "alabaster"
# wide enough for 100-character code lines (the project's line length) beside the sidebar
html_theme_options = {"page_width": "1240px", "sidebar_width": "280px"}
html_title = f"kb-expect {release}"
html_static_path: list[str] = []
html_show_sourcelink = False

# --- optional: links into other projects' docs (needs the network) -------------------------
if os.environ.get("KB_EXPECT_DOCS_INTERSPHINX") == "1":
    extensions.append("sphinx.ext.intersphinx")
    intersphinx_mapping = {
        "python": ("https://docs.python.org/3", None),
        "numpy": ("https://numpy.org/doc/stable", None),
        "networkx": ("https://networkx.org/documentation/stable", None),
    }


# --- builtins in type hints ---------------------------------------------------------------
# A type hint's name is looked up "fuzzily" (any object whose name ends in it), so the
# builtin ``type`` in ``type[KnowledgeSource]`` would match every attribute called ``type``
# (Expectation.type, SourceFailure.type, ...) and warn of an ambiguous reference. A builtin
# name in a hint means the builtin: look it up exactly, where it finds nothing and stays
# plain text (as every name outside this project does while intersphinx is off).
def _builtins_mean_builtins(app: object, doctree: object) -> None:
    import builtins

    from sphinx.addnodes import pending_xref

    for ref in doctree.findall(pending_xref):  # type: ignore[attr-defined]
        if ref.get("refdomain") == "py" and hasattr(builtins, ref.get("reftarget", "")):
            # the Python domain searches fuzzily when the attribute is there at all
            if "refspecific" in ref.attributes:
                del ref["refspecific"]
            ref["py:module"] = ref["py:class"] = None


# --- relative module references --------------------------------------------------------
# ``:mod:`.world``` in a docstring of ``kb_expect.sources.projection.rollout`` means what
# ``from . import world`` would import there: the sibling module. Sphinx instead looks for
# any module whose name ends in ``.world`` and warns when there are two (``kb_expect.io.world``
# too). Resolve such a reference as Python resolves a relative import, when that module
# exists; otherwise leave it to Sphinx.
def _relative_modules_as_python(app: object, doctree: object) -> None:
    import importlib.util

    from sphinx.addnodes import pending_xref

    for ref in doctree.findall(pending_xref):  # type: ignore[attr-defined]
        here = ref.get("py:module")
        if not (ref.get("refdomain") == "py" and ref.get("reftype") == "mod"
                and "refspecific" in ref.attributes and here):
            continue
        spec = importlib.util.find_spec(here)
        package = here if spec is not None and spec.submodule_search_locations else (
            here.rpartition(".")[0])
        target = f"{package}.{ref['reftarget']}"
        try:
            found = importlib.util.find_spec(target) is not None
        except ImportError:
            found = False
        if found:
            ref["reftarget"] = target
            del ref["refspecific"]


def setup(app: object) -> None:
    app.connect("doctree-read", _builtins_mean_builtins)  # type: ignore[attr-defined]
    app.connect("doctree-read", _relative_modules_as_python)  # type: ignore[attr-defined]
