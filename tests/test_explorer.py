"""The report's explorer page (esnsweep/report/explorer.py): its rerun templates, filled in
for any row, are the exact rerun lines; a folder too large for one page becomes a seeded
sample that the page names; the page loads nothing from outside itself. Its behaviour in a
browser: tests/test_notebook_and_browser.py."""

import json
import re

import pytest

from esnsweep.report import explorer, rerun
from esnsweep.runtime import sweep
from esnsweep.runtime.store import load_results


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    import conftest

    cfg = conftest.make_cfg(tmp_path_factory.mktemp("explorer"),
                            "grid.spectral_radius=[0.6,0.9,1.3]",
                            "grid.feedback_range=[1e-15,0.05]", "grid.n_units=[12,20]",
                            "grid.replicates=2")
    sweep.run(cfg, log=lambda *_: None)
    return cfg.output_dir


def _page_data(page: str) -> dict:
    found = re.search(r"<script type='application/json' id='esnsweep-data'>(.*?)</script>",
                      page, re.S)
    return json.loads(found.group(1).replace("<\\/", "</"))


def _fill(data: dict, i: int) -> str:
    """What the page's command(i) does, in Python."""
    def value(name):
        c = data["columns"][name]
        return c["values"][i] if "values" in c else c["levels"][c["codes"][i]]

    return re.sub(r"@(\w+)@", lambda m: str(value(m.group(1))) if m.group(1) in data["integer"]
                  else repr(float(value(m.group(1)))), data["templates"][value("template")])


def test_every_rows_filled_template_is_its_rerun_line(results):
    df = load_results(results)
    axes = ["spectral_radius", "feedback_range", "n_units"]
    data = explorer.payload(df, "nrmse", "NRMSE", False, axes, title="t")
    assert data["rows"] == data["total"] == len(df) == 24
    assert len(data["templates"]) == 1  # one sweep, one task: every row shares a template
    base = rerun.sweep_values(str(df["sweep_name"].iloc[0]))
    for i, (_, row) in enumerate(df.iterrows()):
        assert _fill(data, i) == rerun.rerun_line(row, base)
    assert [d["key"] for d in data["dims"]] == [*axes, "nrmse"]
    assert [d["log"] for d in data["dims"][:3]] == [False, True, False]


def test_a_large_folder_is_a_seeded_sample_and_the_page_says_so(results, tmp_path, monkeypatch):
    df = load_results(results)
    monkeypatch.setattr(explorer, "MAX_ROWS", 10)
    axes = ["spectral_radius", "feedback_range"]
    pages = []
    for out in (tmp_path / "a", tmp_path / "b"):
        out.mkdir()
        path = explorer.write(out, explorer.payload(df, "nrmse", "NRMSE", False, axes))
        pages.append(path.read_text(encoding="utf-8"))
        assert sorted(p.name for p in out.iterdir()) == ["explorer.html"]  # no temp left
    assert pages[0] == pages[1]
    data = _page_data(pages[0])
    assert (data["rows"], data["total"]) == (10, 24)
    assert "24 networks: this page shows a uniform random sample of 10" in pages[0]
    ok = df.loc[df["status"] == "ok", "nrmse"]
    assert (f"<b>All 24 networks</b>: ok {len(ok)}" in pages[0]
            and f"median {ok.median():.4g}" in pages[0])  # of every network, not the sample's
    ids = [data["columns"]["network_id"]["levels"][c]
           for c in data["columns"]["network_id"]["codes"]]
    assert len(set(ids)) == 10 and set(ids) <= set(df["network_id"].tolist())


def test_the_page_needs_nothing_from_outside(results, tmp_path):
    df = load_results(results)
    page = explorer.write(tmp_path, explorer.payload(df, "nrmse", "NRMSE", False,
                                                     ["spectral_radius"])).read_text()
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=['\"]?(https?:)?//", page)
    assert "Plotly" in page and "window.esnsweepExplorer" in page


def test_a_large_page_draws_a_seeded_sample_of_its_lines(results, tmp_path, monkeypatch):
    df = load_results(results)
    monkeypatch.setattr(explorer, "DRAWN_LINES", 7)
    data = explorer.payload(df, "nrmse", "NRMSE", False, ["spectral_radius"])
    assert data["rows"] == 24 and len(data["drawn"]) == 7
    assert data["drawn"] == sorted(set(data["drawn"])) and 0 <= min(data["drawn"])
    assert max(data["drawn"]) < 24
    assert explorer.payload(df, "nrmse", "NRMSE", False, ["spectral_radius"]) == data
    page = explorer.write(tmp_path, data).read_text()
    assert "The plot draws 7 of the 24 networks' lines" in page
    monkeypatch.setattr(explorer, "DRAWN_LINES", 24)
    assert explorer.payload(df, "nrmse", "NRMSE", False, ["spectral_radius"])["drawn"] is None
