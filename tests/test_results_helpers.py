"""esnsweep.best and esnsweep.cells (esnsweep/results.py) on a table whose answers are known,
and on a results folder."""

import numpy as np
import pandas as pd
import pytest

import esnsweep


def _table():
    rng = np.random.default_rng(0)
    rows = []
    for i, (sr, ridge) in enumerate([(a, b) for a in (0.8, 1.0, 1.2) for b in (1e-6, 1e-2)]
                                    * 5):
        rows.append({"network_id": i, "n_units": 50, "spectral_radius": sr, "ridge": ridge,
                     "replicate": i // 6, "nrmse": float(sr + ridge + rng.uniform(0, 0.1)),
                     "accuracy": float(rng.uniform()), "status": "ok", "diverged": False})
    df = pd.DataFrame(rows)
    df.loc[0, ["status", "nrmse"]] = ["diverged", -1.0]  # the least, but not ok
    return df


def test_best_ranks_the_ok_rows_by_the_metric_per_group():
    df = _table()
    top = esnsweep.best(df, top=3)
    ok = df[df["status"] == "ok"].sort_values("nrmse")
    assert top["network_id"].tolist() == ok["network_id"].head(3).tolist()
    per = esnsweep.best(df, top=1, by="spectral_radius")
    assert per["spectral_radius"].tolist() == [0.8, 1.0, 1.2]
    for _, row in per.iterrows():
        assert row["nrmse"] == ok[ok["spectral_radius"] == row["spectral_radius"]]["nrmse"].min()
    high = esnsweep.best(df, top=2, metric="accuracy")  # higher is better for accuracy
    assert high["accuracy"].tolist() == ok["accuracy"].nlargest(2).tolist()


def test_cells_are_the_swept_axes_with_median_quartiles_and_ok_counts():
    df = _table()
    table = esnsweep.cells(df)
    assert list(table.columns[:2]) == ["spectral_radius", "ridge"]
    assert len(table) == 6 and table["networks"].sum() == len(df)
    assert table["median_nrmse"].is_monotonic_increasing
    first = table[(table["spectral_radius"] == 0.8) & (table["ridge"] == 1e-6)].iloc[0]
    mine = df[(df["spectral_radius"] == 0.8) & (df["ridge"] == 1e-6) & (df["status"] == "ok")]
    assert first["ok"] == 4 and first["networks"] == 5
    assert first["median_nrmse"] == mine["nrmse"].median()
    assert first["iqr_nrmse"] == pytest.approx(mine["nrmse"].quantile(0.75)
                                               - mine["nrmse"].quantile(0.25))
    assert esnsweep.cells(df, by=["ridge"])["networks"].tolist() == [15, 15]


def test_mistakes_are_one_line_errors_naming_what_is_allowed():
    df = _table()
    with pytest.raises(esnsweep.ConfigError, match="metric='nrsme' is not a numeric column"):
        esnsweep.best(df, metric="nrsme")
    with pytest.raises(esnsweep.ConfigError, match="by='leak' is not a column"):
        esnsweep.cells(df, by=["leak"])
    with pytest.raises(esnsweep.ConfigError, match="top=0"):
        esnsweep.best(df, top=0)


def test_a_results_folder_is_read_by_its_path(tmp_path):
    rows = esnsweep.sweep(source="narma", task={"washout": 20, "train": 200, "test": 60,
                                                "length": 281},
                          grid={"n_units": [20], "spectral_radius": [0.8, 1.1],
                                "leak_rate": [1.0], "input_scaling": [0.5],
                                "input_bias": [0.0], "ridge": [1e-6], "replicates": 2},
                          output_dir=tmp_path / "out")
    table = esnsweep.cells(tmp_path / "out")
    assert table["spectral_radius"].tolist() == sorted(
        [0.8, 1.1], key=lambda sr: rows[rows["spectral_radius"] == sr]["nrmse"].median())
    assert esnsweep.best(tmp_path / "out", top=1)["nrmse"].iloc[0] == rows["nrmse"].min()
