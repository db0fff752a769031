"""Sphinx helpers for jaxnav's API reference.

``jaxnav`` re-exports its public names lazily from the modules that define them
(``jaxnav._EXPORTS``). Their documentation lives on the module pages
(``jaxnav.mission.result.simulate``), where a docstring's short cross-references
resolve against its own module. This extension adds:

* the directive ``jaxnav-exports``: a table per layer of every top-level name,
  ``jaxnav.<name>``, linked to its entry on the module page, with its summary line;
  built from ``jaxnav._EXPORTS``, so a new export appears by itself, and a name whose
  module page lacks it is a broken link (a warning, an error under ``-W -n``);
* links written to the top-level name (``jaxnav.simulate``) resolve to that entry;
* a short name in a docstring (``:class:`Weights```) resolves as Python resolves it
  in the docstring's module: a name that module imports links to the entry where
  the object is defined; a name the module does not know (a submodule's summary
  line shown on its package's page) links to the one documented jaxnav object of
  that name, if there is exactly one;
* a module's generated page is removed when the module is (it would be left out of
  every toctree), and the API pages are read again on every build: Sphinx does not
  see a docstring or ``jaxnav._EXPORTS`` change, so an incremental build would keep
  the old text;
* each object is documented once, in the module that defines it: a module's
  re-export (in its ``__all__``), a NamedTuple's generated field properties
  ("Alias for field number 0") and a class attribute that the class docstring's
  ``Attributes:`` section already documents are skipped;
* ``jaxnav_unlisted`` in the autosummary templates' context: per module, what
  ``automodule`` leaves out, with the directive that documents each
  (``docs/_templates/autosummary``): the constants of its ``__all__`` (they have
  no doc comments) and its other upper-case constants (docstrings point to them),
  and callables that are not plain functions (``jax.custom_jvp``); a constant shows
  its value, not its type's docstring.
"""

from __future__ import annotations

import ast
import functools
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

from docutils import nodes
from sphinx import addnodes
from sphinx.util import inspect as sphinx_inspect
from sphinx.util.docutils import SphinxDirective

import jaxnav

# what each layer holds (a layer without a title here is titled by the first line of
# its docstring); the tables follow the layers' order, jaxnav._SUBMODULES
_LAYERS = {
    "types": "Pytrees and static configuration",
    "presets": "The paper's and BARN's robot, weights and configuration",
    "maps": "Grid maps and map files (NumPy)",
    "planning": "The A* family, key nodes, routes (NumPy)",
    "control": "The DWA step for one robot and one weight setting (JAX)",
    "mission": "The closed loop: specs, the planning aids, simulate",
    "batch": "Every vmap over robots, weight settings and missions",
    "tune": "Gradient tuning of the weights",
    "experiments": "Scenario, study and tuning files, sweeps, the random suite",
}

# an upper-case module constant
_CONSTANT = re.compile(r"^[A-Z][A-Z0-9_]*$")

# a role in a summary line, shown as its target's text
_ROLE = re.compile(r":[a-z]+:`~?([^`<]*?)(?:\s*<[^>]*>)?`")


def _real_name(name: str) -> str:
    return f"jaxnav.{jaxnav._EXPORTS[name]}.{name}"


def _summary(name: str) -> str:
    module = importlib.import_module(f"jaxnav.{jaxnav._EXPORTS[name]}")
    doc = inspect.getdoc(getattr(module, name)) or ""
    first = doc.split("\n\n")[0].replace("\n", " ").strip()
    first = _ROLE.sub(lambda m: m.group(1).split(".")[-1], first)
    return first.replace("``", "")


def _first_line(module: str) -> str:
    doc = inspect.getdoc(importlib.import_module(module)) or module
    return doc.split("\n")[0].rstrip(".")


class ExportsTable(SphinxDirective):
    """``jaxnav-exports``: the top-level names, one table per layer."""

    def run(self) -> list[nodes.Node]:
        by_layer: dict[str, list[str]] = {}
        for name, module in jaxnav._EXPORTS.items():
            by_layer.setdefault(module.split(".")[0], []).append(name)
        rank = {layer: i for i, layer in enumerate(jaxnav._SUBMODULES)}
        out: list[nodes.Node] = []
        for layer in sorted(by_layer, key=lambda x: (rank.get(x, len(rank)), x)):
            title = _LAYERS.get(layer) or _first_line(f"jaxnav.{layer}")
            out.append(nodes.rubric(text=f"{title} (jaxnav.{layer})"))
            out.append(self._table(sorted(by_layer[layer], key=str.lower)))
        return out

    def _table(self, names: list[str]) -> nodes.table:
        table = nodes.table(classes=["longtable"])
        group = nodes.tgroup(cols=2)
        table += group
        group += nodes.colspec(colwidth=30)
        group += nodes.colspec(colwidth=70)
        body = nodes.tbody()
        group += body
        for name in names:
            ref = addnodes.pending_xref(
                "",
                refdomain="py",
                reftype="obj",
                reftarget=_real_name(name),
                refexplicit=True,
                refwarn=True,
                refdoc=self.env.docname,
            )
            ref += nodes.literal(text=f"jaxnav.{name}")
            row = nodes.row()
            row += nodes.entry("", nodes.paragraph("", "", ref))
            row += nodes.entry("", nodes.paragraph(text=_summary(name)))
            body += row
        return table


def _lookup(module: str | None, cls: str | None, target: str):
    """The object ``target`` names in ``module`` (and ``cls``), or None."""
    scopes = []
    if module:
        try:
            scopes.append(importlib.import_module(module))
        except ImportError:
            return None
        if cls:
            try:
                scopes.insert(0, functools.reduce(getattr, cls.split("."), scopes[0]))
            except AttributeError:
                pass
    for scope in scopes:
        try:
            return functools.reduce(getattr, target.split("."), scope)
        except AttributeError:
            continue
    return None


def _documented_name(domain, obj, last: str) -> str | None:
    """The name under which ``obj`` is documented, or None."""
    if inspect.ismodule(obj):
        return obj.__name__ if obj.__name__ in domain.objects else None
    home = getattr(obj, "__module__", None)
    qualname = getattr(obj, "__qualname__", None)
    if isinstance(home, str) and qualname and f"{home}.{qualname}" in domain.objects:
        return f"{home}.{qualname}"
    # a constant: the documented name of the same object
    for name in domain.objects:
        if name.startswith("jaxnav.") and name.endswith(f".{last}"):
            module, _, attr = name.rpartition(".")
            try:
                if getattr(importlib.import_module(module), attr) is obj:
                    return name
            except (ImportError, AttributeError):
                continue
    return None


def _unique(domain, target: str) -> str | None:
    """The one documented jaxnav object whose name ends with ``.target``."""
    found = [n for n in domain.objects if n.endswith(f".{target}")]
    return found[0] if len(found) == 1 and found[0].startswith("jaxnav.") else None


def _resolve(app, env, node, contnode):
    """Resolve ``jaxnav.<name>`` and names imported into a docstring's module."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    domain = env.get_domain("py")
    name = target.removeprefix("jaxnav.")
    if name != target and name in jaxnav._EXPORTS:
        real = _real_name(name)
    else:
        obj = _lookup(node.get("py:module"), node.get("py:class"), target)
        if obj is not None:
            real = _documented_name(domain, obj, target.rpartition(".")[2])
        else:  # e.g. a submodule's summary line shown on its package's page
            real = _unique(domain, target)
        if real is None or real == target:
            return None
    return domain.resolve_xref(
        env, node["refdoc"], app.builder, "obj", real, node, contnode
    )


def _attributes_section(doc: str) -> set[str]:
    """The names a Google-style ``Attributes:`` section documents."""
    names: set[str] = set()
    inside, indent = False, 0
    for line in doc.splitlines():
        stripped = line.strip()
        if stripped == "Attributes:":
            inside, indent = True, len(line) - len(line.lstrip())
            continue
        if inside and stripped:
            depth = len(line) - len(line.lstrip())
            if depth <= indent:
                inside = False
            elif depth == indent + 4 and ":" in stripped:
                names.add(stripped.split(":")[0].split(" (")[0].strip())
    return names


def _autodoc_context(env) -> tuple[str, str]:
    """The module and class autodoc is documenting the members of."""
    document = getattr(env, "current_document", None)
    if hasattr(document, "autodoc_module"):  # Sphinx >= 9
        return document.autodoc_module or "", document.autodoc_class or ""
    temp = getattr(env, "temp_data", {})
    return temp.get("autodoc:module") or "", temp.get("autodoc:class") or ""


def _skip(app, what, name, obj, skip, options):
    """Document each object once, where it is defined."""
    here, owner = _autodoc_context(app.env)
    if what == "module" and (inspect.isclass(obj) or inspect.isfunction(obj)):
        home = getattr(obj, "__module__", "")
        if here and home.startswith("jaxnav.") and home != here:
            return True
    if what in ("class", "exception"):
        if (getattr(obj, "__doc__", None) or "").startswith("Alias for field number"):
            return True
        if here and owner:
            try:
                cls = functools.reduce(
                    getattr, owner.split("."), importlib.import_module(here)
                )
            except (ImportError, AttributeError):
                return None
            if name in _attributes_section(inspect.getdoc(cls) or ""):
                return True
    return None


def _top_level_names(module) -> set[str]:
    """Names a module's own source binds at its top level."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return set()
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:  # ``A, B = 0, 1`` binds both
                elts = t.elts if isinstance(t, ast.Tuple) else [t]
                names.update(e.id for e in elts if isinstance(e, ast.Name))
    return names


def _unlisted() -> dict[str, list[tuple[str, str]]]:
    """Per module, ``(name, directive)`` for what ``automodule`` leaves out."""
    out: dict[str, list[tuple[str, str]]] = {}
    for module_name in _modules():
        module = importlib.import_module(module_name)
        own = _top_level_names(module)
        listed = list(getattr(module, "__all__", ()))
        constants = sorted(n for n in own if _CONSTANT.match(n) and n not in listed)
        for name in listed + constants:
            obj = getattr(module, name)
            if name not in own or inspect.isclass(obj) or inspect.ismodule(obj):
                continue
            if sphinx_inspect.isroutine(obj):
                continue  # automodule documents it
            if callable(obj) and name not in listed:
                continue
            if callable(obj):
                entry = ("autofunction", "")
            elif " at 0x" in repr(obj):  # no stable value to show
                entry = ("autodata", ":no-value:")
            else:
                entry = ("autodata", "")
            out.setdefault(module_name, []).append((name, *entry))
    return out


def _no_type_docstring(app, what, name, obj, options, lines):
    """A constant's docstring is its type's (``dict() -> new empty dictionary``):
    drop it."""
    if what in ("data", "attribute") and lines and not inspect.isclass(obj):
        if "\n".join(lines).strip() == (inspect.getdoc(type(obj)) or "").strip():
            lines[:] = []


def _modules() -> list[str]:
    """jaxnav's public modules, ``jaxnav`` first."""
    names = ["jaxnav"]
    for info in pkgutil.walk_packages(jaxnav.__path__, "jaxnav."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return names


def _context(app, config):
    config.autosummary_context = {
        **config.autosummary_context,
        "jaxnav_unlisted": _unlisted(),
    }
    # a module that was removed or renamed leaves its generated page behind, which
    # no toctree includes any more (a warning): remove such pages
    generated = Path(app.srcdir) / "api" / "_generated"
    modules = set(_modules())
    for page in generated.glob("*.rst"):
        if page.stem not in modules:
            page.unlink()


def _api_pages(app, env, added, changed, removed) -> list[str]:
    """Every page the docstrings or ``jaxnav._EXPORTS`` make: read them again."""
    return [doc for doc in env.found_docs if doc.startswith("api/")]


def setup(app):
    app.add_directive("jaxnav-exports", ExportsTable)
    app.connect("config-inited", _context)
    app.connect("env-get-outdated", _api_pages)
    app.connect("missing-reference", _resolve)
    app.connect("autodoc-skip-member", _skip)
    # before napoleon's, which would read the type's docstring as Google style
    app.connect("autodoc-process-docstring", _no_type_docstring, priority=100)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
