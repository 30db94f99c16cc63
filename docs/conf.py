"""Sphinx configuration of the cruise_smc documentation.

Build (warnings are errors, every tutorial is executed, no network):

    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import dataclasses
import inspect
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import numpy.typing as npt  # noqa: E402
from sphinx.application import Sphinx  # noqa: E402
from sphinx.pycode import ModuleAnalyzer  # noqa: E402
from sphinx.util.typing import stringify_annotation  # noqa: E402

import cruise_smc  # noqa: E402  (the installed package documents itself)

project = "cruise_smc"
author = "the cruise_smc developers"
copyright = "the cruise_smc developers"
release = cruise_smc.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    # MathJax 3 (its scripts and fonts) copied into _static/mathjax of the built site, and
    # mathjax_path pointed at it (the package's module name has dashes).
    "sphinx-mathjax-offline",
    "myst_nb",
    "testref",
]

# -- sources -------------------------------------------------------------------------------
exclude_patterns = ["_build", "jupyter_execute", "**.ipynb_checkpoints", "README.md"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb"}
root_doc = "index"

# -- MyST and notebook execution -----------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
# Every notebook page is executed at every build; an error in a cell fails the build.
nb_execution_mode = "force"
nb_execution_raise_on_error = True
nb_execution_timeout = 300
nb_execution_show_tb = True
nb_merge_streams = True

# -- API reference from the numpydoc docstrings --------------------------------------------
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "signature"
autodoc_class_signature = "mixed"
napoleon_google_docstring = False
napoleon_numpy_docstring = True
# Attributes listed in a class docstring become fields of that class (no duplicate entries
# with the dataclass fields that autodoc would document too).
napoleon_use_ivar = True
napoleon_use_rtype = False
napoleon_preprocess_types = False

# -- no network at build time: no intersphinx, nothing fetched -----------------------------
# -- and none when reading: every script, style and font is served from the built site -----
# (tests/browser/test_browser.py scans the pages and opens some of them in chromium, offline).

# -- HTML ----------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"cruise_smc {release}"
html_static_path = ["_static"]
html_css_files = ["math.css"]
pygments_style = "sphinx"

# The repository root, for the checked links to tests (see _ext/testref.py).
testref_root = str(HERE.parent)


# -- docstrings of re-exported constants ---------------------------------------------------
# ``cruise_smc.DEFAULT_MAX_EVENTS`` and ``cruise_smc.UNDECIDED`` are documented by ``#:``
# comments where they are defined (cruise_smc.trajectory, cruise_smc.basin), which autodoc
# only reads for the defining module: take the comment from there instead of ``int.__doc__``.
def _reexported_data_doc(
    app: Sphinx, what: str, name: str, obj: object, options: object, lines: list[str]
) -> None:

    module, _, attr = name.rpartition(".")
    if what != "data" or module != "cruise_smc":
        return
    for sub in ("trajectory", "basin", "batch", "axis", "reference", "montecarlo"):
        docs = ModuleAnalyzer.for_module(f"cruise_smc.{sub}").find_attr_docs()
        if ("", attr) in docs:
            lines[:] = [line for line in docs[("", attr)] if line is not None]
            return


# -- class signatures: field names only --------------------------------------------------
# The dataclasses' generated signatures spell every numpy annotation out in full (and show the
# private field ``Trajectory._codes``); their types are in the docstrings, so show the public
# field names with their defaults.
def _public_signature(
    app: Sphinx,
    what: str,
    name: str,
    obj: object,
    options: object,
    signature: str | None,
    return_annotation: str | None,
) -> tuple[str, str | None] | None:
    if what != "class" or not signature or not dataclasses.is_dataclass(obj):
        return None
    params = inspect.signature(obj).parameters  # type: ignore[arg-type]
    public = [
        p.name if p.default is inspect.Parameter.empty else f"{p.name}={p.default!r}"
        for p in params.values()
        if not p.name.startswith("_")
    ]
    return "(" + ", ".join(public) + ")", return_annotation


# -- numpy's ArrayLike by its name ---------------------------------------------------------
# ``npt.ArrayLike`` is a long union; autodoc would print all of it in every signature that
# takes an array (cruise_smc.robot.simulate, ...).
_ARRAY_LIKE = sorted(
    {
        stringify_annotation(npt.ArrayLike, mode)
        for mode in ("smart", "fully-qualified-except-typing", "fully-qualified")
    },
    key=len,
    reverse=True,
)


def _short_array_like(text: str | None) -> str | None:
    if text:
        for long in _ARRAY_LIKE:
            text = text.replace(long, "ArrayLike")
    return text


def _signature(
    app: Sphinx,
    what: str,
    name: str,
    obj: object,
    options: object,
    signature: str | None,
    return_annotation: str | None,
) -> tuple[str | None, str | None]:
    public = _public_signature(app, what, name, obj, options, signature, return_annotation)
    if public is not None:
        signature, return_annotation = public
    return _short_array_like(signature), _short_array_like(return_annotation)


def setup(app: Sphinx) -> None:
    """Connect the hooks above; load MathJax on every page."""
    # Sphinx adds MathJax only to the pages with equations of their own, but the navigation of
    # every page shows the titles of the theory pages, one of which has math ($V_d$).
    app.set_html_assets_policy("always")
    app.connect("autodoc-process-docstring", _reexported_data_doc)
    app.connect("autodoc-process-signature", _signature)
