"""The main job on its reduced setting writes every output and resumes its stages."""

from __future__ import annotations

import csv
import json
import re

import pytest

from jaxnav.experiments import paper
from jaxnav.experiments.random_suite import CONFIGS, METHODS


def _rows(folder, name):
    return csv.DictReader((folder / f"{name}.csv").read_text().splitlines())


def _markdown_tables(text):
    """The header cells of every Markdown table in ``text``."""
    lines = text.splitlines()
    return [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for k, line in enumerate(lines)
        if line.startswith("|") and not (k and lines[k - 1].startswith("|"))
    ]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One reduced run shared by the tests (the resume test reruns into it and
    leaves it complete)."""
    folder = tmp_path_factory.mktemp("reproduce")
    return folder, paper.reproduce(folder, quick=True, progress=False)


@pytest.mark.slow  # the reduced reproduce run (~2 min, most of it compiling)
def test_reproduce_quick_writes_all_files(quick_run):
    tmp_path, result = quick_run
    expected = {"tables.csv", "fig4.png", "fig5.png", "fig6.png", "fig7.png",
                "fig8.png", "fig9.png", "fig10.png", "fig10.gif",
                "random_scenarios.csv", "random_summary.csv", "results.json",
                "report.md"}  # fmt: skip
    assert expected <= set(result["files"])
    for name in expected:
        assert (tmp_path / name).stat().st_size > 0
    temps = [p for p in tmp_path.rglob("*") if p.name.startswith(".")]
    assert temps == []  # no temporaries, no lock file left
    assert (tmp_path / "fig10.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    tables = list(_rows(tmp_path, "tables"))
    assert {r["table"] for r in tables} == {"I", "II", "III"}
    assert all(r["success"] == "True" for r in tables)
    summary = list(_rows(tmp_path, "random_summary"))
    assert [(r["config"], r["method"]) for r in summary] == [
        (c, m) for c in CONFIGS for m in METHODS
    ]
    missions = list(_rows(tmp_path, "random_scenarios"))
    assert len(missions) == 3 * len(CONFIGS) * result["info"]["n_scenarios"]
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["versions"]["jax"] and saved["settings"]["quick"] is True
    report = (tmp_path / "report.md").read_text()
    assert "Tables I-III" in report and "Random scenarios" in report
    # every figure of the folder is embedded by its relative path, and only those
    embedded = re.findall(r"!\[[^\]]+\]\(([^)]+)\)", report)
    figures = sorted(p.name for p in tmp_path.glob("*") if p.suffix in (".png", ".gif"))
    assert sorted(embedded) == figures and len(embedded) >= 7
    assert {"fig4.png", "fig5.png", "fig6.png"} <= set(embedded)
    for name in ("fig4.png", "fig5.png", "fig6.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # every table at most 10 columns wide; the summary's columns all shown somewhere
    headers = _markdown_tables(report)
    assert len(headers) >= 5 and max(len(h) for h in headers) <= 10, headers
    shown = {c for h in headers for c in h}
    assert set(summary[0]) <= shown, set(summary[0]) - shown
    # the figure scenarios behave as the paper's figures claim, as the paper wrote
    # the method and with the planning aids
    figs = result["figures"]
    for name in ("fig7", "fig9", "fig10", "fig8_improved"):
        assert figs[name]["success"] and figs[f"{name}_aids"]["success"], name
    assert all(any(v) for v in figs["fig7"]["discs_on_path"].values())
    # Fig. 8: the traditional DWA (paper-literal) is trapped by the cup
    assert not figs["fig8_traditional"]["success"]


@pytest.mark.slow  # a second reproduce run (~25 s)
def test_reproduce_resumes_finished_stages_and_recomputes_a_lost_one(
    quick_run, monkeypatch
):
    tmp_path, first = quick_run
    assert first["settings"]["resumed_stages"] == []
    saved = json.loads((tmp_path / "results.json").read_text())
    (tmp_path / "fig9.png").unlink()  # a lost output: the figure stage reruns
    calls = []

    def must_not_run(*a, **k):
        raise AssertionError("a finished stage was recomputed")

    monkeypatch.setattr(paper, "astar_tables", must_not_run)
    monkeypatch.setattr(paper, "random_study", must_not_run)
    original = paper.figure_runs

    def counted(*args):
        calls.append(1)
        return original(*args)

    monkeypatch.setattr(paper, "figure_runs", counted)
    again = paper.reproduce(tmp_path, quick=True, progress=False)
    assert again["settings"]["resumed_stages"] == ["tables", "random"]
    assert len(calls) == 1 and (tmp_path / "fig9.png").is_file()
    resaved = json.loads((tmp_path / "results.json").read_text())
    for k in ("tables", "summary", "info"):
        assert resaved[k] == saved[k]

    def untimed(figs):  # the planner's wall time is the one thing that may differ
        out = {}
        for k, v in figs.items():
            plan = v.get("plan")
            out[k] = {**v, "plan": {**plan, "time_s": None} if plan else plan}
        return out

    assert untimed(resaved["figures"]) == untimed(saved["figures"])  # same missions
