"""Atomic output: the target appears whole or not at all."""

from __future__ import annotations

import pytest

from jaxnav.atomic import atomic_path


def test_atomic_path_replaces_the_target_only_on_success(tmp_path):
    target = tmp_path / "sub" / "report.md"
    with atomic_path(target) as tmp:
        assert tmp.suffix == ".md" and tmp.parent == target.parent
        tmp.write_text("new")
    assert target.read_text() == "new"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert target.read_text() == "new"  # the previous file is untouched
    assert sorted(p.name for p in target.parent.iterdir()) == ["report.md"]
