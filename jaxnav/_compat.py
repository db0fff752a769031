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
            ``__all__``.
        renamed: old name -> ``(module, new name)`` for names that changed.

    Returns:
        ``__getattr__(name)``: the object, after a ``DeprecationWarning``; an
        ``AttributeError`` for names that never existed.
    """
    renamed = dict(renamed or {})

    def __getattr__(name: str):
        if name in renamed:
            module, new = renamed[name]
        else:
            found = [m for m in modules if name in getattr(m, "__all__", ())]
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
