"""Atomic output: the target appears whole or not at all."""

from __future__ import annotations

import pytest

from jaxnav.atomic import atomic_path, check_target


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


def test_temporaries_are_unique_and_errors_name_the_target(tmp_path):
    target = tmp_path / "part.parquet"
    with atomic_path(target) as a, atomic_path(target) as b:
        assert a != b and a.name.startswith(".part.") and a.suffix == ".parquet"
        a.write_text("a")
        b.write_text("b")
    assert target.read_text() in ("a", "b")
    with pytest.raises(IsADirectoryError, match=f"cannot write {tmp_path}/d.png"):
        with atomic_path(tmp_path / "d.png") as tmp:
            tmp.write_text("png")
            (tmp_path / "d.png").mkdir()  # meanwhile a folder took the file's place
    assert not tmp.exists()


def test_check_target_refuses_folders_files_as_parents_and_wrong_suffixes(tmp_path):
    (tmp_path / "file.txt").write_text("x")
    assert check_target(tmp_path / "new" / "deeper" / "a.png", (".png",))
    with pytest.raises(NotADirectoryError, match="file.txt is not a folder"):
        check_target(tmp_path / "file.txt" / "a.png")
    with pytest.raises(IsADirectoryError, match="it is a folder"):
        check_target(tmp_path)
    with pytest.raises(ValueError, match=r"expected a \.gif file, got suffix '\.png'"):
        check_target(tmp_path / "a.png", (".gif",))
