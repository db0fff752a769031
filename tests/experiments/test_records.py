"""Fingerprinted records: a stage is reused under the same stamp and recomputed
otherwise; a folder's manifest refuses another study; writes leave no temporary."""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest

from jaxnav.experiments import records
from jaxnav.experiments.scenario import ScenarioError


def test_stamp_adds_the_result_versions_and_fingerprints_the_record():
    fp, record = records.stamp({"key": {"n": 3}})
    assert set(record["versions"]) == set(records.RESULT_VERSIONS)
    assert fp == records.fingerprint(record)
    assert fp != records.stamp({"key": {"n": 4}})[0]
    assert records.fingerprint({"a": 1, "b": 2}) == records.fingerprint(
        {"b": 2, "a": 1}
    )


def test_stage_is_reused_until_its_key_a_needed_file_or_fresh_changes(tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return {"value": (1, 2), "n": len(calls)}

    (tmp_path / "fig.png").write_bytes(b"png")
    first, reused = records.stage(tmp_path, "s", {"k": 1}, compute, ["fig.png"])
    assert not reused and first == {"value": [1, 2], "n": 1}  # as JSON reads back
    again, reused = records.stage(tmp_path, "s", {"k": 1}, compute, ["fig.png"])
    assert reused and again == first and len(calls) == 1
    assert records.stage(tmp_path, "s", {"k": 2}, compute)[1] is False  # new key
    assert records.stage(tmp_path, "s", {"k": 2}, compute, fresh=True)[1] is False
    (tmp_path / "fig.png").unlink()
    assert records.stage(tmp_path, "s", {"k": 2}, compute, ["fig.png"])[1] is False
    assert len(calls) == 4
    saved = json.loads((tmp_path / "stages" / "s.json").read_text())
    assert (
        saved["key"] == {"k": 2}
        and saved["fingerprint"] == records.stamp({"key": {"k": 2}})[0]
    )


def test_an_unreadable_stage_is_recomputed(tmp_path):
    (tmp_path / "stages").mkdir()
    (tmp_path / "stages" / "s.json").write_text("{not json")
    assert records.saved_fingerprint(tmp_path / "stages" / "s.json") is None
    result, reused = records.stage(tmp_path, "s", {}, lambda: 7)
    assert (result, reused) == (7, False)


def test_claim_writes_once_and_refuses_another_fingerprint(tmp_path):
    path = tmp_path / "out" / "study.json"
    records.claim(path, {"fingerprint": "abc", "x": 1})
    records.claim(path, {"fingerprint": "abc", "x": 2})  # same study: resume
    assert json.loads(path.read_text())["x"] == 1
    with pytest.raises(ScenarioError, match=r"study.json: fingerprint = 'abc'"):
        records.claim(path, {"fingerprint": "def"})
    assert sorted(p.name for p in path.parent.iterdir()) == ["study.json"]


def test_strict_json_has_no_nan_or_infinity():
    data = {
        "a": math.nan,
        "b": [math.inf, -math.inf, 1.5],
        "c": np.float32(np.nan),
        "d": np.arange(3),
        "e": (np.int64(2), np.bool_(True)),
        1: "key",
    }
    text = records.dumps(data)
    want = {"a": None, "b": [None, None, 1.5], "c": None, "d": [0, 1, 2]}
    assert json.loads(text) == {**want, "e": [2, True], "1": "key"}
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict {c}"))


def test_a_stage_with_nan_is_saved_strict_and_reads_back_the_same(tmp_path):
    first, _ = records.stage(tmp_path, "s", {}, lambda: {"mean": math.nan, "n": 0})
    again, reused = records.stage(tmp_path, "s", {}, lambda: pytest.fail("reused"))
    assert reused and first == again == {"mean": None, "n": 0}
    assert "NaN" not in (tmp_path / "stages" / "s.json").read_text()


@pytest.mark.parametrize("text", ["[1, 2]", '"text"', "{bad", "\xff\xfe"])
def test_a_record_that_is_not_an_object_has_no_fingerprint(tmp_path, text):
    path = tmp_path / "study.json"
    path.write_bytes(text.encode("latin-1"))
    assert records.read_record(path) is None and records.saved_fingerprint(path) is None
    with pytest.raises(ScenarioError, match="fingerprint = None"):
        records.claim(path, {"fingerprint": "abc"})


def test_digests_see_content_not_names(tmp_path):
    (tmp_path / "a.map").write_text("x")
    (tmp_path / "b.map").write_text("x")
    assert records.file_digest(tmp_path / "a.map") == records.file_digest(
        tmp_path / "b.map"
    )
    occ = np.zeros((3, 4), bool)
    moved = occ.copy()
    moved[1, 2] = True
    assert records.array_digest(occ) != records.array_digest(moved)
    assert records.array_digest(occ) != records.array_digest(occ.reshape(4, 3))


def test_folder_lock_refuses_a_second_holder_without_waiting(tmp_path):
    with records.folder_lock(tmp_path / "out"):
        with pytest.raises(records.FolderBusyError, match="another jaxnav run"):
            with records.folder_lock(tmp_path / "out", wait=False):
                pass
    with records.folder_lock(tmp_path / "out", wait=False):  # free again
        assert (tmp_path / "out" / records.LOCK_NAME).is_file()
    assert list((tmp_path / "out").iterdir()) == []  # the holder removed its file


def test_a_waiting_run_takes_the_lock_after_its_file_was_removed(tmp_path):
    """The waiter blocks on the first holder's file, which that holder removes as it
    leaves: the waiter must then hold the folder's new lock file, so a third run
    is refused while the waiter is inside."""
    out = tmp_path / "out"
    waiting, inside, leave = (threading.Event() for _ in range(3))

    def second():
        with records.folder_lock(out, notify=lambda _: waiting.set()):
            inside.set()
            leave.wait(30)

    with records.folder_lock(out):
        thread = threading.Thread(target=second)
        thread.start()
        assert waiting.wait(30)
        time.sleep(0.2)  # let it block on this holder's file
    try:
        assert inside.wait(30)
        with pytest.raises(records.FolderBusyError):
            with records.folder_lock(out, wait=False):
                pass
    finally:
        leave.set()
        thread.join(30)
    assert not (out / records.LOCK_NAME).exists()


def test_lock_held_sees_another_holder_and_creates_nothing(tmp_path):
    out = tmp_path / "out"
    assert not records.lock_held(out / records.LOCK_NAME) and not out.exists()
    with records.folder_lock(out):
        assert records.lock_held(out / records.LOCK_NAME)
    assert not records.lock_held(out / records.LOCK_NAME)
