import numpy as np
import pandas as pd
import pytest

from esnsweep.runtime import sweep
from esnsweep.report import boxplot as bp
from esnsweep.report import render


def test_box_stats_follow_the_paper():
    v = np.concatenate([np.linspace(1, 2, 96), [50.0, 1e6, np.inf, np.nan]])
    s = bp.box_stats(v)
    assert s.n_diverged == 2
    assert s.q25 == pytest.approx(np.quantile(np.where(np.isfinite(v), v, 1e30), 0.25))
    lo, hi = s.fences
    assert hi == pytest.approx(s.q75 + 2 * (s.q75 - s.q25))
    assert 50.0 in s.extremes and 1e6 in s.extremes and 1e30 in s.extremes
    assert s.minimum == 1.0
    assert s.mean > 1e27  # the sentinel counts in the mean


def test_boxplot_on_any_dataframe_and_single_value_axis():
    rng = np.random.default_rng(0)
    df = pd.DataFrame({"a": np.repeat([1, 2, 3], 50), "b": 7.0,
                       "err": 10 ** rng.normal(0, 2, 150)})
    ax = bp.boxplot(df, "a", "err")
    assert len(ax.get_xticks()) == 3
    fig = bp.boxplot_panels(df, ["a", "b"], "err")
    assert len(fig.axes) == 1  # the single-value axis b gets no panel
    assert bp.boxplot_panels(df, ["b"], "err") is None
    with pytest.raises(ValueError, match="column 'zz' is not in the table"):
        bp.boxplot(df, "zz", "err")


def test_report_renders_from_parquet(cfg_factory, tmp_path):
    cfg = cfg_factory("grid.spectral_radius=[0.6,0.9]", "grid.feedback_range=[1e-15,0.05]",
                      "grid.replicates=3")
    sweep.run(cfg, log=lambda *_: None)
    page = render.render_report(cfg.output_dir, tmp_path / "rep")
    html = page.read_text()
    assert "Networks by status" in html and "data:image/png;base64," in html
    assert (tmp_path / "rep" / "boxplots_task_rel.png").stat().st_size > 1000
    with pytest.raises(FileNotFoundError, match="does not exist"):
        render.render_report(tmp_path / "nothing", tmp_path / "rep2")
    # The demo's grid is none of the paper's sets: its expectations are not judged here.
    assert "Expectations from the papers: verdicts" not in html
    assert "demo is none of the paper&#x27;s three sets" in html and "not judged here" in html
    assert "not reproduced" not in html


def test_the_papers_verdicts_only_on_the_papers_sets():
    from esnsweep.studies.motor import applies

    rows = pd.DataFrame({"sweep_name": "motor_primitives/set1", "n_units": 20,
                         "spectral_radius": np.repeat([0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0], 81),
                         "connectivity": np.tile(np.repeat(np.arange(1, 10) / 10, 9), 7),
                         "feedback_range": np.tile(np.arange(1, 10) / 100, 63)})
    judged, note = applies(rows)  # set 1's grid (one replicate: a reading of it)
    assert len(judged) == len(rows) and note is None
    regularised = rows.assign(sweep_name="motor_primitives/regularised/set1")
    assert applies(regularised)[1] is None
    partial = rows[rows["spectral_radius"] < 0.9]  # set 1's name, not its radii
    judged, note = applies(partial)
    assert judged.empty and "other values of spectral_radius than the paper's set1" in note
    both = pd.concat([rows, partial.assign(sweep_name="demo")])
    judged, note = applies(both)
    assert len(judged) == len(rows) and "demo is none of the paper's three sets" in note


def test_all_diverged_still_renders_and_says_so(cfg_factory, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    import esnsweep

    cfg = cfg_factory("grid.spectral_radius=[0.6,0.9]", "grid.feedback_range=[0.05]",
                      "grid.replicates=2")
    sweep.run(cfg, log=lambda *_: None)
    df = esnsweep.load_results(cfg.output_dir)
    df["nrmse"] = np.inf
    df["status"] = "diverged"
    df["diverged"] = True
    (tmp_path / "bad").mkdir()
    meta = pq.read_schema(next(cfg.output_dir.glob("part-*.parquet"))).metadata
    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           b"esnsweep": meta[b"esnsweep"]})
    pq.write_table(table, tmp_path / "bad" / "part-0000000-0000003.parquet")
    html = render.render_report(tmp_path / "bad", tmp_path / "rep").read_text()
    assert "Every network diverged or was degenerate" in html


def test_two_results_folders_in_one_report(cfg_factory, tmp_path):
    a = cfg_factory("grid.spectral_radius=[0.6,0.9]", "grid.feedback_range=[1e-15]",
                    "grid.replicates=2", "task.scheme=task_rel", f"output_dir={tmp_path}/a")
    b = cfg_factory("grid.spectral_radius=[0.6,0.9]", "grid.feedback_range=[1e-15]",
                    "grid.replicates=2", "task.scheme=joint_rel", f"output_dir={tmp_path}/b")
    for c in (a, b):
        sweep.run(c, log=lambda *_: None)
    html = render.render_report([a.output_dir, b.output_dir], tmp_path / "both",
                                generalisation_sample=2).read_text()
    assert "demo — task_rel" in html and "demo — joint_rel" in html
    assert html.count("<h2>Generalisation") == 1 and (tmp_path / "both" / "generalisation.png").exists()


def test_navigation_report_sections(tmp_path, monkeypatch):
    from esnsweep.runtime import config
    from esnsweep.studies.navigation import task as tasks
    from esnsweep.studies.navigation import demonstrations

    small = {1: demonstrations.demonstration(1, 40), 2: demonstrations.demonstration(2, 60)}
    monkeypatch.setattr(tasks, "navigation_logs", lambda: small)
    cfg = config.validate(config.compose([
        "sweep=navigation/offline", "grid.replicates=2", "grid.n_units=[20]", "workers=1",
        "progress=false", "report=false", f"output_dir={tmp_path}/r"]))
    sweep.run(cfg, log=lambda *_: None)
    html = render.render_report(cfg.output_dir, tmp_path / "rep").read_text()
    assert "Off-line errors: inputs img" in html and "E-C8" in html
    assert (tmp_path / "rep" / "arena_paths.png").exists()
    assert "Warm-up" not in html and "E-C1" not in html


def test_tick_labels_of_an_axis_share_one_notation():
    from esnsweep.report.boxplot import format_levels

    assert format_levels([1e-15, 1e-5, 0.01, 0.08, 1.0]) == ["1e-15", "1e-5", "1e-2", "8e-2",
                                                             "1e0"]
    assert format_levels([0.4, 0.5, 1.0]) == ["0.4", "0.5", "1"]
    assert format_levels([0.0, 1e-4]) == ["0", "1e-4"]
    assert format_levels([10, 20]) == ["10", "20"]


def test_the_report_reads_a_few_columns_of_every_row_and_whole_rows_of_few(cfg_factory,
                                                                           tmp_path,
                                                                           monkeypatch):
    """A report of millions of rows holds the columns it draws from (text shared by the rows)
    and reads whole rows only for the networks it lists or replays (esnsweep.report.source)."""
    import esnsweep
    from esnsweep.report.source import SOURCE, Results
    from esnsweep.runtime import store

    grid = ("grid.spectral_radius=[0.6,0.9]", "grid.feedback_range=[1e-15,0.05]",
            "grid.replicates=3")
    for i in range(2):  # two shard jobs into one folder: their ids interleave across parts
        sweep.run(cfg_factory(*grid, f"shard={i}/2", "chunk_size=2"), log=lambda *_: None)
    folder = cfg_factory(*grid).output_dir
    full = esnsweep.load_results(folder)
    assert len(list(folder.glob("part-*.parquet"))) > 2
    columns = ["task_config", "status", "nrmse", "feedback_range", "amplitude_ratio"]
    lean = store.read_columns([folder], [*columns, "recovered"])  # a sine study's column
    assert list(lean.columns) == ["network_id", *columns]  # none of these rows has it
    n = len(full)
    assert lean["network_id"].tolist() == full["network_id"].tolist() == list(range(n))
    for c in columns:
        assert lean[c].astype(str).tolist() == full[c].astype(str).tolist(), c
    assert lean["task_config"].dtype == object
    assert lean["task_config"].iloc[0] is lean["task_config"].iloc[-1]  # one string object

    other = cfg_factory(*grid, "task.scheme=joint_rel", f"output_dir={tmp_path}/b")
    sweep.run(other, log=lambda *_: None)
    both = Results([folder, other.output_dir])
    table = both.table(["scheme", "nrmse"])
    assert table[SOURCE].tolist() == [0] * n + [1] * n
    picked = table.iloc[[n + 8, 3, n + 3]]  # network 8 of b, 3 of a, 3 of b
    whole = both.whole(picked)
    assert whole.index.tolist() == picked.index.tolist()
    assert whole["network_id"].tolist() == [8, 3, 3]
    assert whole["scheme"].tolist() == ["joint_rel", "task_rel", "joint_rel"]
    assert whole["nrmse"].tolist() == picked["nrmse"].tolist()
    assert "amplitude_ratio" in whole.columns and "amplitude_ratio" not in table.columns

    read = []
    real = store.read_columns
    monkeypatch.setattr(store, "read_columns",
                        lambda paths, cols, source=None: read.append(list(cols))
                        or real(paths, cols, source))
    html = render.render_report(folder, tmp_path / "rep", generalisation_sample=2).read_text()
    assert read and set(read[0]) <= {*render.REPORT_COLUMNS, "nrmse"}
    best = full.sort_values(["nrmse", "network_id"]).head(10)
    table_html = html.split("<h2>Best networks")[1].split("</table>")[0]
    order = [int(c.split("<td>")[1].split("</td>")[0])
             for c in table_html.split("<tr>")[1:]]  # the header row has a style
    assert order == best["network_id"].tolist()  # ties by network_id


def test_a_scatter_of_many_networks_draws_a_seeded_sample_and_counts_every_diverged(
        monkeypatch):
    from esnsweep.report import interactions

    rng = np.random.default_rng(1)
    df = pd.DataFrame({"a": rng.uniform(0, 1, 500), "err": 10 ** rng.normal(0, 1, 500)})
    df.loc[::10, "err"] = np.inf  # 50 diverged
    monkeypatch.setattr(interactions, "SCATTER_DOTS", 100)
    figs = [interactions.scatter_panels(df, ["a"], "err") for _ in range(2)]
    dots = [sum(len(c.get_offsets()) for c in f.axes[0].collections) for f in figs]
    assert dots == [100, 100]
    assert [tuple(map(tuple, c.get_offsets())) for c in figs[0].axes[0].collections] == \
        [tuple(map(tuple, c.get_offsets())) for c in figs[1].axes[0].collections]  # seeded
    assert figs[0].axes[0].get_legend().get_texts()[0].get_text() == "diverged (50)"


def test_a_box_of_many_outliers_draws_one_marker_per_distinct_position():
    """Beyond DISTINCT markers a box draws one per 1/DISTINCT of the axis (the same figure);
    fewer are drawn as they are."""
    v = 10 ** np.random.default_rng(2).uniform(-3, 2, 50_000)
    few = v[:100]
    assert bp._distinct(few, 1e-3, 1e2, True) is few
    drawn = bp._distinct(v, 1e-3, 1e2, True)
    step = 5 / bp.DISTINCT  # decades per position
    assert len(drawn) <= bp.DISTINCT + 1 and len(drawn) > bp.DISTINCT // 2

    def gap(points, to):  # each point's distance to the nearest of the sorted ``to``
        i = np.clip(np.searchsorted(to, points), 1, len(to) - 1)
        return np.minimum(np.abs(points - to[i - 1]), np.abs(points - to[i]))

    logs, marks = np.sort(np.log10(v)), np.log10(drawn)
    assert gap(marks, logs).max() <= step / 2 + 1e-9  # every marker stands where a value is
    assert gap(logs, marks).max() <= step / 2 + 1e-9  # every value has its marker
    linear = bp._distinct(np.linspace(0, 1, 10_000), 0.0, 1.0, False)
    assert len(linear) == bp.DISTINCT + 1 and linear[0] == 0 and np.isclose(linear[-1], 1)
