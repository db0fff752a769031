"""The NumPy planner modules never import jax, directly or via other jaxnav modules."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "jaxnav"
NUMPY_MODULES = ["grid", "mapio", "rosmap", "astar", "keynodes"]
FORBIDDEN = {"jax", "jaxlib", "optax", "flax", "equinox", "jaxtyping"}


def _imports(module: str) -> tuple[set[str], set[str]]:
    """(top-level external packages, jaxnav submodules) imported by jaxnav/module.py."""
    return _source_imports((PACKAGE / f"{module}.py").read_text())


def _source_imports(source: str) -> tuple[set[str], set[str]]:
    """(top-level external packages, jaxnav submodules) imported anywhere in source,
    including inside functions."""
    tree = ast.parse(source)
    external, internal = set(), set()

    def add(name: str) -> None:
        parts = name.split(".")
        if parts[0] == "jaxnav":
            if len(parts) > 1:
                internal.add(parts[1])
        else:
            external.add(parts[0])

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from . import x / from .x import y
                base = node.module.split(".")[0] if node.module else None
                internal.update([base] if base else [a.name for a in node.names])
            elif node.module == "jaxnav":
                internal.update(a.name for a in node.names)
            else:
                add(node.module)
    return external, internal


def _closure(module: str) -> dict[str, set[str]]:
    """External imports of ``module`` and every jaxnav module it imports, by module."""
    seen: dict[str, set[str]] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen or not (PACKAGE / f"{name}.py").is_file():
            continue
        external, internal = _imports(name)
        seen[name] = external
        todo.extend(internal)
    return seen


@pytest.mark.parametrize("module", NUMPY_MODULES)
def test_numpy_module_imports_no_jax(module):
    if not (PACKAGE / f"{module}.py").is_file():
        pytest.skip(f"jaxnav/{module}.py does not exist yet")
    bad = {m: ext & FORBIDDEN for m, ext in _closure(module).items() if ext & FORBIDDEN}
    assert not bad, f"jaxnav.{module} imports JAX packages via {bad}"


@pytest.mark.parametrize(
    ("source", "external", "internal"),
    [
        ("import jax.numpy as jnp", {"jax"}, set()),
        ("def f():\n    from jax import lax", {"jax"}, set()),
        ("import optax, numpy", {"optax", "numpy"}, set()),
        ("from jaxnav.dwa import rollout", set(), {"dwa"}),
        ("from jaxnav import batch", set(), {"batch"}),
        ("from . import costs", set(), {"costs"}),
        ("from .mission import run", set(), {"mission"}),
    ],
)
def test_import_scan_sees_every_import_form(source, external, internal):
    assert _source_imports(source) == (external, internal)


def test_import_scan_follows_jaxnav_modules():
    assert _imports("grid")[0] >= {"numpy", "scipy"}
    assert "grid" in _imports("mapio")[1]


def test_importing_numpy_modules_loads_no_jax_at_run_time():
    present = [m for m in NUMPY_MODULES if (PACKAGE / f"{m}.py").is_file()]
    code = (
        "import sys\n"
        + "".join(f"import jaxnav.{m}\n" for m in present)
        + "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        + repr(sorted(FORBIDDEN))
        + ")\nassert not bad, bad\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr


def test_every_public_name_resolves_to_its_module():
    import importlib

    import jaxnav

    for name, module in jaxnav._EXPORTS.items():
        obj = getattr(jaxnav, name)
        assert obj is getattr(importlib.import_module(f"jaxnav.{module}"), name)
    with pytest.raises(AttributeError, match="no_such_name"):
        jaxnav.no_such_name  # noqa: B018
