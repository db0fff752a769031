"""Sphinx configuration of jaxnav's documentation site.

Build it from the repository root (warnings are errors, every cross-reference is
checked):

    pip install -e ".[docs]"
    sphinx-build -W -n --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS / "_ext"))

import jaxnav  # noqa: E402  (after the path set-up above, for the version)

project = "jaxnav"
author = "jaxnav contributors"
copyright = "jaxnav contributors, MIT licence"  # noqa: A001 (Sphinx's name)
version = release = jaxnav.__version__

extensions = [
    "myst_nb",  # Markdown pages (MyST) and the notebooks
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",  # Google-style docstrings
    "jaxnav_api",  # docs/_ext: the table of top-level names, `jaxnav.<name>` links
]

html_theme = "furo"
html_title = f"jaxnav {release}"
templates_path = ["_templates"]
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**.ipynb_checkpoints"]
# .rst first: autosummary writes its generated module pages with the first suffix
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# --- Markdown -------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3  # `page.md#a-heading` links are checked too

# --- the notebooks --------------------------------------------------------------------
# Rendered from the committed files as they are (committed without outputs), never
# executed: a build needs neither a kernel nor minutes of simulation.
nb_execution_mode = "off"
# Sphinx reads sources only below docs/, and the notebooks belong in notebooks/ (CI
# runs them there with nbmake). So each build copies notebooks/*.ipynb to
# docs/notebooks/, a git-ignored build input; a file is copied only when it changed,
# so that an unchanged notebook is not read again.
_NOTEBOOKS = DOCS / "notebooks"
_NOTEBOOKS.mkdir(exist_ok=True)
for _src in sorted((ROOT / "notebooks").glob("*.ipynb")):
    _dst = _NOTEBOOKS / _src.name
    if not _dst.exists() or _dst.read_bytes() != _src.read_bytes():
        shutil.copyfile(_src, _dst)
for _dst in _NOTEBOOKS.glob("*.ipynb"):  # one removed from notebooks/
    if not (ROOT / "notebooks" / _dst.name).exists():
        _dst.unlink()

# --- the API reference ----------------------------------------------------------------
# One page per module, generated from the docstrings at build time
# (docs/api/_generated/, git-ignored), so a new module gets its page by itself.
autosummary_generate = True
# every name of a module's __all__, constants included (they have no docstrings)
autodoc_default_options = {
    "members": True,
    "undoc-members": True,
    "show-inheritance": True,
}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

# -n (nitpicky) checks every cross-reference. jaxnav's own must resolve; those to
# other projects cannot, since the build reaches no other site (no intersphinx), so
# they are accepted by name here and only here.
nitpicky = True
# Private names (a leading underscore) are not documented, so a docstring that
# points to one is accepted too.
nitpick_ignore_regex = [
    (r"py:.*", r"(jax|jaxlib|jaxtyping|numpy|np|jnp|optax|pandas|pd|pyarrow)(\..*)?"),
    (r"py:.*", r"(matplotlib|PIL|scipy|filelock|tqdm|cma|optuna|yaml)(\..*)?"),
    # the standard library
    (r"py:.*", r"(pathlib|collections|typing|json|os|io|concurrent|argparse)(\..*)?"),
    # jax.Array in annotations (``from jax import Array``); builtin generics, which
    # napoleon's attribute types give whole (``tuple[float, float]``)
    (r"py:class", r"Array"),
    (r"py:class", r"(tuple|list|dict|set|frozenset|type)\[.*"),
    (r"py:.*", r"(.*\.)?_[A-Za-z]\w*"),
]
# public helpers outside their module's __all__ (so not documented) that a docstring
# names
nitpick_ignore = [("py:func", "barn_stage")]
