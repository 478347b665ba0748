"""The engine's input-driven layout (esnsweep.core.sequences) against the NumPy oracle
(tests/reference.py::sequence_run), network by network, for every objective and switch:
forecasting with a free run, regression over ragged sequences with output feedback, state
noise, a leak and an input bias, and classification from the last and the mean state."""

import numpy as np
import pandas as pd
import pytest
import reference

import esnsweep
from esnsweep.core import grid, sequences

SMALL = {"n_units": [12, 20], "connectivity": [0.3], "replicates": 2, "input_bias": [0.0]}


def _compare(rows, check_free=False):
    ok = rows[rows["status"] == "ok"]
    assert len(ok) == len(rows), rows["status"].value_counts()
    for _, row in rows.iterrows():
        net = esnsweep.rebuild(row)
        ref = reference.sequence_run(net)
        if net.data.objective == "classify":
            assert row["accuracy"] == ref["accuracy"]
            continue
        assert abs(row["nrmse"] - ref["nrmse"]) <= 1e-7 * (1 + ref["nrmse"]), (row["nrmse"],
                                                                               ref["nrmse"])
        assert abs(row["r2"] - ref["r2"]) <= 1e-7
        if check_free:
            assert row["valid_steps"] == ref["valid_steps"]


def test_forecast_with_free_run_leak_and_bias_matches_the_oracle():
    rows = esnsweep.sweep(source="mso", task={"free_run": 30, "washout": 50, "train": 300,
                                               "test": 100, "length": 451, "mso": {"count": 2}},
                          grid={**SMALL, "spectral_radius": [0.8], "leak_rate": [0.5, 1.0],
                                "input_scaling": [0.5], "input_bias": [0.2],
                                "ridge": [1e-8]})
    assert {"free_run_nrmse", "valid_steps"} <= set(rows.columns)
    assert (rows["sampling"] == 300).all() and (rows["test"] == 100).all()
    _compare(rows, check_free=True)


def test_regression_over_ragged_sequences_with_feedback_and_noise_matches_the_oracle(tmp_path):
    rng = np.random.default_rng(1)
    lengths = [60, 85, 70, 90, 75]
    u = [rng.uniform(-1, 1, (n, 2)) for n in lengths]
    y = [np.column_stack([np.roll(s[:, 0], 2), s[:, 0] * s[:, 1]]) for s in u]
    np.savez(tmp_path / "ragged.npz", inputs=np.concatenate(u), targets=np.concatenate(y),
             lengths=np.array(lengths))
    rows = esnsweep.sweep(data=str(tmp_path / "ragged.npz"),
                          task={"washout": 10, "train": 3, "normalisation": "minmax"},
                          grid={**SMALL, "spectral_radius": [0.9], "feedback_range": [0.1],
                                "noise_level": [1e-4], "input_scaling": [1.0], "ridge": [0.0]},
                          esn={"readout": "pinv"})
    assert (rows["sampling"] == sum(n - 10 for n in lengths[:3])).all()
    assert (rows["test"] == sum(n - 10 for n in lengths[3:])).all()
    _compare(rows)


@pytest.mark.parametrize("state", ["last", "mean"])
def test_classification_matches_the_oracle(state):
    rows = esnsweep.sweep(source="waveforms",
                          task={"washout": 5, "state": state, "shuffle": True,
                                "waveforms": {"sequences": 40, "length": 30, "classes": 3}},
                          grid={**SMALL, "spectral_radius": [0.9], "input_scaling": [1.0],
                                "ridge": [1e-6]})
    assert rows["class_recall"].map(len).eq(3).all()
    _compare(rows)


def test_batched_equals_unbatched_and_chunks_do_not_matter(tmp_path):
    """A network's row is the same whatever else runs beside it: one network alone, the
    whole grid at once, or through the command line in chunks of 3 with a resume."""
    task = {"washout": 20, "train": 200, "test": 60, "length": 281}
    g = {"n_units": [10, 30], "spectral_radius": [0.7, 1.1], "input_scaling": [0.5],
         "leak_rate": [1.0], "input_bias": [0.0],
         "replicates": 2, "ridge": [1e-6]}
    whole = esnsweep.sweep(source="narma", task=task, grid=g)
    one = esnsweep.sweep(source="narma", task=task,
                         grid={**g, "n_units": [30], "spectral_radius": [1.1],
                               "replicates": 1, "stream_offset": int(whole["rng_stream"].iloc[-1])})
    last = whole.iloc[-1]
    assert one["nrmse"].iloc[0] == last["nrmse"] and one["mse"].iloc[0] == last["mse"]
    out = tmp_path / "chunks"
    esnsweep.sweep(source="narma", task=task, grid=g, output_dir=out,
                   overrides=["chunk_size=3", "workers=1", "progress=false"])
    parts = sorted(out.glob("part-*.parquet"))
    parts[1].unlink()  # as if killed: the rerun computes only that part
    chunked = esnsweep.sweep(source="narma", task=task, grid=g, output_dir=out,
                             overrides=["chunk_size=3", "workers=1", "progress=false"])
    cols = [c for c in whole.columns if c not in ("task_config",)]
    pd.testing.assert_frame_equal(chunked[cols].reset_index(drop=True),
                                  whole[cols].reset_index(drop=True), check_exact=True)


def test_valid_steps_counts_the_steps_before_the_error_first_exceeds_the_threshold():
    d = np.ones((6, 1))
    y = d + np.array([0.0, 0.1, 0.2, 0.5, 0.1, 0.0])[:, None]
    assert int(sequences.valid_steps(y, d, 0.4)) == 3
    assert int(sequences.valid_steps(d, d, 0.4)) == 6
    y[0, 0] = np.nan
    assert int(sequences.valid_steps(y, d, 0.4)) == 0


def test_the_grid_features_see_feedback():
    g = {a: [0.0] for a in grid.AXES} | {"leak_rate": [1.0], "feedback_range": [0.0, 0.1]}
    assert grid.features(g)["feedback"] and not grid.features({**g, "feedback_range": [0.0]})[
        "feedback"]


def test_ridge_chosen_on_a_validation_split_of_the_training_steps(tmp_path):
    """``esn.ridge_select=validation``: each row's validation NRMSE is the oracle's (a readout
    fitted on all but the last training steps, scored on those), one ridge value per
    network is chosen, the least, and the figures are the same however the sweep is
    chunked and with the value swept alone."""
    ridges = [1e-6, 1e-2, 1.0]
    grid_ = {**SMALL, "n_units": [20], "spectral_radius": [0.9], "leak_rate": [1.0],
             "input_scaling": [0.5], "ridge": ridges, "replicates": 3}
    task = {"washout": 20, "train": 200, "test": 60, "length": 281}
    esn_ = {"ridge_select": "validation", "validation_fraction": 0.25}
    rows = esnsweep.sweep(source="narma", task=task, grid=grid_, esn=esn_)
    assert (rows["validation_fraction"] == 0.25).all()
    for _, row in rows.iterrows():
        net = esnsweep.rebuild(row)
        ref = reference.sequence_run(net)
        d, xs = net.data, ref["states"]
        train = [(s, n) for n in range(1, d.steps + 1) for s in range(d.n_sequences)
                 if d.role[s, n] == 1]
        m = np.array([xs[s, n] for s, n in train])
        y = np.array([d.targets[s, n] for s, n in train])
        v = 50  # round(0.25 * 200)
        mu_m, mu_y = m[:-v].mean(axis=0), y[:-v].mean(axis=0)
        mc, yc = m[:-v] - mu_m, y[:-v] - mu_y
        w = np.linalg.solve(mc.T @ mc + row["ridge"] * np.eye(m.shape[1]), mc.T @ yc).T
        pred = m[-v:] @ w.T + (mu_y - w @ mu_m)
        want = np.sqrt(np.mean((pred - y[-v:]) ** 2, axis=0) / np.var(y[-v:], axis=0)).mean()
        assert abs(row["validation_nrmse"] - want) <= 1e-7 * (1 + want), (row, want)
    for _, net_rows in rows.groupby("replicate"):
        assert net_rows["ridge_chosen"].sum() == 1
        best = net_rows.loc[net_rows["validation_nrmse"].idxmin()]
        assert best["ridge_chosen"]
    chunked = esnsweep.sweep(source="narma", task=task, grid=grid_, esn=esn_,
                             output_dir=tmp_path / "chunked", overrides=["chunk_size=3"])
    chunked = chunked.sort_values("network_id").reset_index(drop=True)
    ordered = rows.sort_values("network_id").reset_index(drop=True)
    assert np.array_equal(chunked["validation_nrmse"], ordered["validation_nrmse"])
    assert np.array_equal(chunked["ridge_chosen"], ordered["ridge_chosen"])
    alone = esnsweep.sweep(source="narma", task=task, grid={**grid_, "ridge": [1e-2]},
                           esn=esn_)
    mine = ordered[ordered["ridge"] == 1e-2].sort_values("replicate")
    assert np.array_equal(alone.sort_values("replicate")["validation_nrmse"],
                          mine["validation_nrmse"])
    assert alone["ridge_chosen"].all()
