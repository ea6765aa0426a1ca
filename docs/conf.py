"""Sphinx configuration of the dlcc_pin docs.

Build (strict: a warning fails it): ``pip install -e '.[docs]' && sphinx-build -W --keep-going
-b html docs docs/_build/html``. Nothing is fetched while building: the theme, MyST and MathJax
(sphinx-mathjax-offline) come from the docs extra. The case-file reference, the command
reference, the API page and the performance tables are generated from the code and from
benchmarks/ at build time (``_ext/generated.py``).
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import dlcc_pin  # noqa: E402

project = "dlcc_pin"
author = "the dlcc_pin authors"
copyright = "the dlcc_pin authors, BSD-3-Clause"
release = version = dlcc_pin.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",
    "generated",
    "plaintext",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_inherit_docstrings = False  # the package's own words only (not concurrent.futures')
autodoc_default_options = {"members": True}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # Attributes: as fields, not a second description of each attribute

html_theme = "furo"
html_title = f"dlcc_pin {release}"
html_static_path: list[str] = []
