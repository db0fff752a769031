"""The main job on its reduced setting writes every output."""

from __future__ import annotations

import csv
import json

from jaxnav.reproduce import METHODS, reproduce


def _rows(folder, name):
    return csv.DictReader((folder / f"{name}.csv").read_text().splitlines())


def test_reproduce_quick_writes_all_files(tmp_path):
    result = reproduce(tmp_path, quick=True, progress=False)
    expected = {"tables.csv", "fig7.png", "fig8.png", "fig9.png", "fig10.png",
                "fig10.gif", "random_scenarios.csv", "random_summary.csv",
                "results.json", "report.md"}  # fmt: skip
    assert expected <= set(result["files"])
    for name in expected:
        assert (tmp_path / name).stat().st_size > 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temps
    assert (tmp_path / "fig10.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    tables = list(_rows(tmp_path, "tables"))
    assert {r["table"] for r in tables} == {"I", "II", "III"}
    assert all(r["success"] == "True" for r in tables)
    summary = list(_rows(tmp_path, "random_summary"))
    assert [r["method"] for r in summary] == list(METHODS)
    missions = list(_rows(tmp_path, "random_scenarios"))
    assert len(missions) == 3 * result["info"]["n_scenarios"]
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["versions"]["jax"] and saved["settings"]["quick"] is True
    report = (tmp_path / "report.md").read_text()
    assert "Tables I-III" in report and "Random scenarios" in report
    # the figure scenarios behave as the paper's figures claim
    assert result["figures"]["fig10"]["success"]
    assert result["figures"]["fig7"]["success"]
    assert all(any(v) for v in result["figures"]["fig7"]["discs_on_path"].values())
