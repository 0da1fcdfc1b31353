"""Sphinx configuration of the amsip_pin documentation.

Build (from the repository root; warnings fail the build):

    sphinx-build -W -b html docs docs/_build/html

The build writes only into docs/_build (or the output folder given) and docs/auto_examples
(the gallery sphinx-gallery generates from examples/); both are git-ignored. No network: no
intersphinx. ``AMSIP_DOCS_QUICK=1`` executes only a few gallery scripts (the others are listed
with their code but not run), for CI.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
REPO = DOCS.parent
sys.path.insert(0, str(REPO))  # the checkout's amsip_pin, not another installed copy
sys.path.insert(0, str(DOCS / "_ext"))

import amsip_docs  # noqa: E402  (docs/_ext: generated pages, the gallery's scraper)

import amsip_pin  # noqa: E402

project = "amsip_pin"
author = "amsip_pin contributors"
copyright = "amsip_pin contributors, BSD-3-Clause"
release = amsip_pin.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx_autodoc_typehints",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 served from _static/mathjax: no CDN, no network
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "amsip_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = [
    "_build",
    "Thumbs.db",
    ".DS_Store",
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    "auto_examples/*.zip",
    "auto_examples/*.json",
    "auto_examples/*.md5",
    # tutorials of features still being built: one file each, added to the toctree with them
    *amsip_docs.PENDING_PAGES,
]
templates_path: list[str] = []
smartquotes = False  # command lines keep their "--" (no en dashes, no curly quotes)

# ----- Markdown (MyST) ------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# ----- autodoc, napoleon, type hints ----------------------------------------------------------
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "description"  # sphinx-autodoc-typehints renders them in the description
autodoc_preserve_defaults = True
autoclass_content = "class"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
typehints_fully_qualified = False
always_document_param_types = False
typehints_defaults = "comma"
# Docstrings are plain text with formulas in them (``t_i*``, ``|x|``): autodoc-process-docstring
# in amsip_docs makes them safe reStructuredText before they are parsed.
suppress_warnings = [
    "sphinx_autodoc_typehints.forward_reference",
    "sphinx_autodoc_typehints.guarded_import",
]

# ----- HTML -----------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"amsip_pin {release}"
html_static_path: list[str] = []
html_theme_options = {
    "source_repository": "",
    "navigation_with_keys": True,
}
html_show_sourcelink = False

# ----- the gallery: examples/ ------------------------------------------------------------------
QUICK = os.environ.get("AMSIP_DOCS_QUICK", "") not in ("", "0")

sphinx_gallery_conf = {
    "examples_dirs": str(REPO / "examples"),
    "gallery_dirs": "auto_examples",
    # executed: every script except those that need a server, a display or a browser
    # (the live MeshCat view, the MeshCat screenshot, the MuJoCo viewer); in quick mode
    # only a few. The others are listed with their code, not run.
    "filename_pattern": amsip_docs.gallery_pattern(QUICK),
    "ignore_pattern": r"__init__\.py",
    "within_subsection_order": "FileNameSortKey",
    # figures a script leaves open (matplotlib), and the PNG files a figure script writes
    "image_scrapers": ("matplotlib", "amsip_docs.png_scraper"),
    "reset_argv": "amsip_docs.gallery_argv",
    "write_computation_times": False,  # no sg_execution_times.rst in the source folder
    "download_all_examples": False,
    "show_signature": False,
    "remove_config_comments": True,
    "min_reported_time": 1,
    "abort_on_example_error": False,
    "only_warn_on_example_error": False,
    "capture_repr": (),
}
