"""The import contract: the NumPy side never imports jax, directly or through other
jaxnav modules; ``import jaxnav`` and ``jaxnav plan`` load no jax; every public name
of ``jaxnav`` resolves. (pyproject.toml's import-linter contracts check the layers.)
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "jaxnav"
FORBIDDEN = {"jax", "jaxlib", "optax", "flax", "equinox", "jaxtyping"}
# every module of the NumPy layers, and what parses scenario and study files
NUMPY_MODULES = sorted(
    [f"{layer}.{p.stem}" for layer in ("maps", "planning")
     for p in (PACKAGE / layer).glob("*.py") if p.stem != "__init__"]
    + ["types", "presets", "atomic", "control.reference", "experiments.config",
       "experiments.scenario", "experiments.study", "experiments.astar_study",
       "experiments.tune_study", "tune.settings", "memory"]
)  # fmt: skip


def _file(module: str) -> Path | None:
    """The package's ``__init__.py`` or ``jaxnav/<module>.py`` ("" is the root)."""
    base = PACKAGE.joinpath(*module.split(".")) if module else PACKAGE
    for cand in (base / "__init__.py", base.with_suffix(".py")):
        if cand.is_file():
            return cand
    return None


def _source_imports(source: str, package: str = "") -> tuple[set[str], set[str]]:
    """(top-level external packages, jaxnav modules) imported anywhere in
    ``source``, including inside functions; ``package`` resolves relative imports."""
    external, internal = set(), set()

    def add(name: str) -> None:
        parts = name.split(".")
        if parts[0] == "jaxnav":
            internal.add(".".join(parts[1:]))
        else:
            external.add(parts[0])

    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # from . import x / from .x import y
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                parts = ["jaxnav", *filter(None, base), node.module or ""]
                module = ".".join(filter(None, parts))
            else:
                module = node.module
            add(module)
            if module.split(".")[0] == "jaxnav":  # names may be submodules
                for alias in node.names:
                    sub = f"{module}.{alias.name}".split(".", 1)[1]
                    if _file(sub) is not None:
                        internal.add(sub)
    return external, internal


def _closure(module: str) -> dict[str, set[str]]:
    """External imports of ``module``, of every jaxnav module it imports and of the
    packages above them (their ``__init__`` runs first), by module."""
    seen: dict[str, set[str]] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        path = _file(name)
        if name in seen or path is None:
            continue
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        external, internal = _source_imports(path.read_text(), package)
        seen[name] = external
        parts = name.split(".")
        todo.extend(internal | {".".join(parts[:i]) for i in range(len(parts))})
    return seen


@pytest.mark.parametrize("module", NUMPY_MODULES)
def test_numpy_module_imports_no_jax(module):
    assert _file(module) is not None, module
    bad = {m: ext & FORBIDDEN for m, ext in _closure(module).items() if ext & FORBIDDEN}
    assert not bad, f"jaxnav.{module} imports JAX packages via {bad}"


@pytest.mark.parametrize(
    ("source", "external", "internal"),
    [
        ("import jax.numpy as jnp", {"jax"}, set()),
        ("def f():\n    from jax import lax", {"jax"}, set()),
        ("import optax, numpy", {"optax", "numpy"}, set()),
        ("from jaxnav.control.dwa import rollout", set(), {"control.dwa"}),
        ("from jaxnav import batch", set(), {"", "batch"}),
        ("from jaxnav.maps import grid", set(), {"maps", "maps.grid"}),
        ("from . import costs", set(), {"control", "control.costs"}),
        ("from .dwa import select_control", set(), {"control.dwa"}),
    ],
)
def test_import_scan_sees_every_import_form(source, external, internal):
    assert _source_imports(source, "control") == (external, internal)


def test_import_scan_follows_jaxnav_modules_and_packages():
    closure = _closure("planning.astar")
    assert {"planning", "maps.grid", "planning.keynodes", ""} <= set(closure)
    assert closure["maps.grid"] >= {"numpy", "scipy"}
    assert "jax" in _closure("mission.loop")["mission.loop"]  # the scan sees jax


def _run(code: str) -> None:
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr


_NO_JAX = (
    "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
    + repr(sorted(FORBIDDEN))
    + ")\nassert not bad, bad\n"
)


def test_numpy_side_and_file_parsing_load_no_jax_at_run_time():
    studies = Path(__file__).resolve().parents[1] / "studies"
    _run(
        "import sys\n"
        + "".join(f"import jaxnav.{m}\n" for m in NUMPY_MODULES)
        + "import jaxnav\n"
        + "jaxnav.load_scenario('fig10')\n"
        + f"jaxnav.load_study({str(studies / 'sweeps' / 'weights_and_k.toml')!r})\n"
        + "jaxnav.experiments.tune_study.parse_tune_study("
        "{'suite': {'random': {'n': 1}}, 'holdout': {'random': {'n': 1}}})\n"
        + "jaxnav.plan(jaxnav.builtin_map('paper_15x15'), (14, 0), (0, 14))\n"
        + _NO_JAX
    )


def test_cli_help_and_plan_load_no_jax(capsys):
    _run(
        "import sys, contextlib, io\n"
        "from jaxnav import cli\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert cli.main(['plan', 'paper_15x15', '--start', '0,14',"
        " '--goal', '14,0']) == 0\n"
        "    try:\n"
        "        cli.main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n" + _NO_JAX
    )


def test_every_public_name_resolves():
    import jaxnav

    for name in jaxnav.__all__:
        assert getattr(jaxnav, name) is not None, name
    assert jaxnav.fit.__module__ == "jaxnav.tune.optimize"
    assert jaxnav.load_scenario.__module__ == "jaxnav.experiments.scenario"
    with pytest.raises(AttributeError, match="no_such_name"):
        jaxnav.no_such_name  # noqa: B018
