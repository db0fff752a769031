"""The one validator of jaxnav's TOML files (scenarios, studies; NumPy-free).

:func:`read_toml` reads a file; :class:`Validator` checks the parsed tables key by
key, numbers against a :class:`Range`. Every error is a :class:`ScenarioError` (a
``ValueError``) whose message names the file, the key (``obstacles[2].vx``,
``planners[1].lam``) and the value. The bounds that keep a run's size in check
(:data:`MAX_STEPS`, :data:`MAX_OBSTACLES`, :data:`MAX_RANDOM`) live here too.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "MAX_STEPS",
    "MAX_OBSTACLES",
    "MAX_RANDOM",
    "ScenarioError",
    "Range",
    "FINITE",
    "Validator",
    "read_toml",
]

MAX_STEPS = 1_000_000  # scan steps of one mission (a day at dt = 0.1 s; int32-safe)
MAX_OBSTACLES = 10_000  # dynamic discs of one scenario
MAX_RANDOM = 100_000  # seeded random scenarios of one study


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


@dataclass(frozen=True)
class Range:
    """The interval a number must lie in; an infinite end is allowed only when it is
    closed (``Range(0, math.inf)`` takes ``inf``, :data:`FINITE` does not)."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False

    def __contains__(self, v: float) -> bool:
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below  # False for NaN

    def describe(self) -> str:
        """``"must be in (0, 100]"``, ``"must be finite and >= 0"``, ..."""
        lo_inf, hi_inf = math.isinf(self.lo), math.isinf(self.hi)
        if lo_inf and hi_inf:
            return "must be finite" if self.lo_open and self.hi_open else "any number"
        finite = (
            " finite and"
            if (lo_inf and self.lo_open) or (hi_inf and self.hi_open)
            else ""
        )
        if hi_inf:
            return f"must be{finite} {'>' if self.lo_open else '>='} {self.lo:g}"
        if lo_inf:
            return f"must be{finite} {'<' if self.hi_open else '<='} {self.hi:g}"
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"must be in {left}{self.lo:g}, {self.hi:g}{right}"


FINITE = Range(lo_open=True, hi_open=True)  # any finite number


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

    def number(
        self, t: dict, name: str, key: str, default=None, within: Range | None = None
    ) -> float:
        """``t[key]`` as a float (not NaN, and in ``within`` when given), or
        ``default`` (required when None)."""
        full = f"{name}.{key}"
        if key not in t:
            if default is None:
                raise ScenarioError(f"{self.source}: {full} is required")
            return float(default)
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            self.fail(full, v, "must be a number")
        try:
            x = float(v)
        except OverflowError:  # an integer beyond float range
            self.fail(full, v, (within or FINITE).describe())
        if math.isnan(x):
            self.fail(full, v, "must not be NaN")
        if within is not None and x not in within:
            self.fail(full, v, within.describe())
        return x

    def integer(self, t: dict, full: str, default, lo: int, required=False, hi=None):
        """``t[key]`` (``key`` the last part of ``full``) as an int in
        ``[lo, hi]``, or ``default``."""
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
        if hi is not None and v > hi:
            self.fail(full, v, f"must be <= {hi:,}")
        return int(v)
