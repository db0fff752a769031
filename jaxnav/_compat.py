"""Deprecated names of the 0.1 flat layout, kept for one release (removed in 0.3).

:func:`moved_names` makes the module ``__getattr__`` that serves an old name from
the module it moved to, with a :class:`DeprecationWarning` naming the new path. It
is used by the packages whose names were flat modules in 0.1 (``jaxnav.mission``,
``jaxnav.tune``, ``jaxnav.plot``), by :mod:`jaxnav.batch` for the stacking helpers
it no longer holds, and by ``jaxnav/__init__.py`` for the other flat modules
(``import jaxnav.dwa`` and the like). CHANGELOG.md lists every move. Imports nothing
from jaxnav.
"""

from __future__ import annotations

import importlib
import importlib.util
import warnings
from collections.abc import Callable, Mapping, Sequence
from types import ModuleType

__all__ = ["moved_names"]


def moved_names(
    old: str,
    modules: Sequence[ModuleType],
    renamed: Mapping[str, tuple[ModuleType, str]] | None = None,
) -> Callable[[str], object]:
    """A module ``__getattr__`` for the 0.1 module ``old``.

    Args:
        old: the old module's name, e.g. ``"jaxnav.dwa"``.
        modules: where its public names live now, searched in order by their
            ``__all__``: modules, or module names imported at the first lookup
            (so that importing a package does not import its heavy modules).
        renamed: old name -> ``(module, new name)`` for names that changed.

    Returns:
        ``__getattr__(name)``: the object, after a ``DeprecationWarning``; an
        ``AttributeError`` for names that never existed.
    """
    renamed = dict(renamed or {})

    def __getattr__(name: str):
        if name.startswith("__") or _is_submodule(old, name):
            # the module protocol (__path__, ...), or a submodule not yet imported:
            # the import system imports it after this AttributeError
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        if name in renamed:
            module, new = renamed[name]
        else:
            found = [
                m
                for m in (
                    importlib.import_module(m) if isinstance(m, str) else m
                    for m in modules
                )
                if name in getattr(m, "__all__", ())
            ]
            if not found:
                raise AttributeError(f"module {old!r} has no attribute {name!r}")
            module, new = found[0], name
        warnings.warn(
            f"{old}.{name} is deprecated and will be removed in jaxnav 0.3; "
            f"use {module.__name__}.{new}",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(module, new)

    return __getattr__


def _is_submodule(package: str, name: str) -> bool:
    try:
        return importlib.util.find_spec(f"{package}.{name}") is not None
    except ImportError:  # ``package`` is no package
        return False
