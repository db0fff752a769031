"""The one validator of jaxnav's TOML files (scenarios, studies; NumPy-free).

:func:`read_toml` reads a file; :class:`Validator` checks the parsed tables key by
key. Every error is a :class:`ScenarioError` (a ``ValueError``) whose message names
the file, the key (``obstacles[2].vx``, ``planners[1].lam``) and the value.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

__all__ = ["ScenarioError", "Validator", "read_toml"]


class ScenarioError(ValueError):
    """A scenario or study file (or dict) is malformed; the message names the file,
    the key and the value."""


def read_toml(path: Path, what: str) -> tuple[str, dict]:
    """``(text, table)`` of a TOML file; ``what`` (``"scenario"``, ``"study"``) names
    it in the errors."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: {what} file not found") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text: {exc}") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: invalid TOML: {exc}") from None


class Validator:
    """Typed lookups in parsed tables, with errors bound to one source."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, value, why: str):
        """Raise ``ScenarioError("<source>: <key> = <value!r>: <why>")``."""
        raise ScenarioError(f"{self.source}: {key} = {value!r}: {why}")

    def table(self, t, name: str, allowed):
        """Check ``t`` is a table whose keys are all in ``allowed``."""
        if not isinstance(t, dict):
            self.fail(name or "<top>", t, "must be a table")
        for k in t:
            if k not in allowed:
                full = f"{name}.{k}" if name else k
                self.fail(full, t[k], f"unknown key (allowed: {', '.join(allowed)})")

    def section(self, data: dict, name: str, required: bool = False) -> dict:
        """The table ``data[name]`` (``{}`` when absent and not required)."""
        if name not in data:
            if required:
                raise ScenarioError(f"{self.source}: [{name}] section is missing")
            return {}
        t = data[name]
        if not isinstance(t, dict):
            self.fail(name, t, "must be a table")
        return t

    def number(self, t: dict, name: str, key: str, default=None) -> float:
        """``t[key]`` as a float (not NaN), or ``default`` (required when None)."""
        full = f"{name}.{key}"
        if key not in t:
            if default is None:
                raise ScenarioError(f"{self.source}: {full} is required")
            return float(default)
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            self.fail(full, v, "must be a number")
        if math.isnan(v):
            self.fail(full, v, "must not be NaN")
        return float(v)

    def integer(self, t: dict, full: str, default, lo: int, required=False):
        """``t[key]`` (``key`` the last part of ``full``) as an int ``>= lo``, or
        ``default``."""
        key = full.rsplit(".", 1)[-1]
        if key not in t:
            if required:
                raise ScenarioError(f"{self.source}: {full} is required")
            return default
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(full, v, "must be an integer")
        if v < lo:
            self.fail(full, v, f"must be >= {lo}")
        return int(v)
