"""The Python API (esnsweep.run, esnsweep.evaluate), esnsweep-best and the interaction views,
as a notebook user meets them."""

import os
import shlex
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from conftest import FAST, results_in

import esnsweep
from esnsweep.cli import best
from esnsweep.report import render

SMALL = [*FAST, "grid.n_units=[8,12]", "grid.spectral_radius=[0.6,0.9]",
         "grid.feedback_range=[1e-8,0.05]", "grid.replicates=2"]


def test_run_is_the_command_line_and_resumes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    df = esnsweep.run("demo", SMALL)
    folder = tmp_path / "results"
    (made,) = [p for p in results_in(folder) if p.name.startswith("demo,")]
    assert "grid.n_units=8_12" in made.name and len(df) == 16
    pd.testing.assert_frame_equal(df, esnsweep.load_results(made))
    assert df["status"].eq("ok").sum() >= 8
    again = esnsweep.run("demo", SMALL)  # finished: read back, nothing recomputed
    pd.testing.assert_frame_equal(df, again)
    plan = esnsweep.run("demo", [*SMALL, "dry_run=true"])
    assert len(plan) == 16 and "rng_stream" in plan
    with pytest.raises(esnsweep.ConfigError, match="grid.connectivity value 2"):
        esnsweep.run("demo", [*SMALL, "grid.connectivity=[2]"])


def test_evaluate_scores_a_table_like_the_sweep(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    df = esnsweep.run("demo", SMALL)
    table = df[["network_id", "rng_stream", "n_units", "spectral_radius", "feedback_range",
                "connectivity", "replicate"]].sample(frac=1.0, random_state=3)
    rows = esnsweep.evaluate(table, task="motor_primitives", overrides=FAST)
    assert rows["network_id"].tolist() == table["network_id"].tolist()  # the table's order
    mine = df.set_index("network_id").loc[rows["network_id"]]
    np.testing.assert_array_equal(rows["nrmse"].to_numpy(), mine["nrmse"].to_numpy())
    with pytest.raises(esnsweep.ConfigError, match="table column n_units value 0"):
        esnsweep.evaluate(table.assign(n_units=0), overrides=FAST)
    with pytest.raises(esnsweep.ConfigError, match="no column 'spectral_radius'"):
        esnsweep.evaluate(table.drop(columns="spectral_radius"), overrides=FAST)
    with pytest.raises(esnsweep.ConfigError, match="did you mean 'leak_rate'"):
        esnsweep.evaluate(table.assign(leak_rat=0.5), overrides=FAST)
    with pytest.raises(esnsweep.ConfigError, match="sets an axis the table gives"):
        esnsweep.evaluate(table, overrides=[*FAST, "grid.connectivity=0.5"])
    with pytest.raises(esnsweep.ConfigError, match="esn.readout=pinv ignores it"):
        esnsweep.evaluate(table.assign(ridge=1e-6), overrides=FAST)
    ridged = esnsweep.evaluate(table.assign(ridge=1e-6), esn={"readout": "ridge"},
                               overrides=FAST)
    assert (ridged["ridge"] == 1e-6).all() and (ridged["readout"] == "ridge").all()
    extra = esnsweep.evaluate(df.head(3), overrides=FAST)  # a results table's own columns
    np.testing.assert_array_equal(extra["nrmse"].to_numpy(), df["nrmse"].head(3).to_numpy())


def test_best_lines_rerun_exactly_the_network_they_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    df = esnsweep.run("demo", SMALL)
    (made,) = results_in(tmp_path / "results")
    r = subprocess.run([sys.executable, "-m", "esnsweep.cli.best", str(made), "--by", "n_units",
                        "--top", "1"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = [ln.strip() for ln in r.stdout.splitlines() if ln.startswith("  esnsweep ")]
    assert len(lines) == 2  # one per size
    top = best.best(df, "nrmse", ["n_units"], 1)
    for line, (_, row) in zip(lines, top.iterrows()):
        args = shlex.split(line)[1:]
        # The line gives the sweep, the axes, one replicate and the stream; the phases of
        # this test's sweep are part of it (they differ from the demo's).
        assert "grid.replicates=1" in args and f"grid.stream_offset={row.rng_stream}" in args
        out = tmp_path / f"rerun{row.network_id}"
        done = subprocess.run([sys.executable, "-m", "esnsweep", *args, f"output_dir={out}",
                               "report=false", "progress=false", "workers=1"],
                              capture_output=True, text=True, timeout=300,
                              env={**os.environ, "PYTHONUNBUFFERED": "1"})
        assert done.returncode == 0, done.stderr
        (again,) = esnsweep.load_results(out).itertuples()
        assert again.nrmse == row.nrmse and again.train_nrmse == row.train_nrmse
    worst = best.best(df, "nrmse", top=1, maximize=True)
    assert worst["nrmse"].iloc[0] == df.loc[df.status == "ok", "nrmse"].max()
    piped = subprocess.run(f"{shlex.quote(sys.executable)} -m esnsweep.cli.best "
                           f"{shlex.quote(str(made))} --top 50 | head -1", shell=True,
                           capture_output=True, text=True, timeout=300)
    assert "Traceback" not in piped.stderr and piped.stdout.startswith("network_id=")
    bad = subprocess.run([sys.executable, "-m", "esnsweep.cli.best", str(made), "--by", "size"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "'size' is not a column" in bad.stderr


def test_report_of_a_design_has_scatter_and_heat_maps(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    esnsweep.run("demo", [*FAST, "grid.design=sobol", "grid.samples=32", "grid.replicates=1",
                          "grid.spectral_radius={low: 0.2, high: 1.4}",
                          "grid.feedback_range={low: 1e-12, high: 0.1, log: true}",
                          "grid.n_units=[8,12]", "output_dir=design"])
    page = render.render_report(tmp_path / "design", tmp_path / "rep")
    text = page.read_text()
    assert "scatter_task_rel.png" in text and "heatmaps_task_rel.png" in text
    assert "boxplots" not in text  # no box per sampled value
    assert (tmp_path / "rep" / "heatmaps_task_rel.png").stat().st_size > 10_000


def test_esnsweep_best_streams_and_ranks_as_on_the_whole_table(tmp_path, monkeypatch):
    """esnsweep-best reads a few columns a block of parts at a time and the printed rows
    whole (store.rows_of): the same networks, in the same order, ties included, as best()
    on the whole table; rows_of gives exactly the rows load_results holds."""
    import numpy as np
    import pandas as pd

    from esnsweep.runtime import store

    rng = np.random.default_rng(5)
    header = {"sweep_name": "t", "total_networks": 600}
    for j in range(3):  # three shard writers, parts of 50 rows
        w = store.ResultStore.open(tmp_path / "r", "abc", header, log=lambda *a: None,
                                   shard=(j, 3))
        ids = np.arange(j, 600, 3)
        for k in range(0, len(ids), 50):
            part = ids[k : k + 50]
            w.write_part(pd.DataFrame({
                "network_id": part, "n_units": 10 + 10 * (part % 4),
                "spectral_radius": 0.5 + 0.1 * (part % 5), "connectivity": 0.9,
                "nrmse": rng.choice([0.1, 0.2, 0.3, np.nan, 5.0], size=len(part)),
                "status": np.where(part % 7 == 0, "diverged", "ok"), "blob": "x" * 100}), {})
    files = store.result_files(tmp_path / "r")
    whole = store.load_results(files)
    monkeypatch.setattr(best, "PARTS_AT_ONCE", 2)
    for by, top, maximize in (((), 7, False), (("n_units",), 3, False),
                              (("n_units", "spectral_radius"), 2, True)):
        got, axes = best.streamed_best(files, "nrmse", list(by), top, maximize,
                                       ["n_units", "spectral_radius", "connectivity"])
        want = best.best(whole, "nrmse", list(by), top, maximize)
        assert list(got["network_id"]) == list(want["network_id"]), (by, top)
        assert axes == ["n_units", "spectral_radius"]
    picked = [3, 4, 299, 598, 0]
    pd.testing.assert_frame_equal(store.rows_of(files, picked),
                                  whole[whole["network_id"].isin(picked)].reset_index(drop=True))
    assert len(store.rows_of(files, [10_000])) == 0
