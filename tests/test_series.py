"""The data task end to end, as a researcher meets it: each objective swept from the
command line into parquet and a report; the field's metrics where their theory says what
they must be (memory capacity, a separable classification); resume after SIGKILL; rebuild
refusing a changed file; a search over accuracy; esnsweep-best's rerun line."""

import json
import os
import shlex
import signal
import subprocess
import sys
import time

import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

import esnsweep
from esnsweep.core import esn, sequences
from esnsweep.core.engine import sequences_shared
from esnsweep.core.settings import settings_for
from esnsweep.runtime import config
from esnsweep.studies.series import task as task_mod

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
QUICK = ["grid.replicates=2", "grid.spectral_radius=[0.8,1.0]", "grid.leak_rate=[1.0]",
         "grid.input_bias=[0.0]",
         "grid.input_scaling=[0.5]", "grid.n_units=[20]", "progress=false", "workers=1"]


def cli(*args, cwd, **kw):
    return subprocess.run([sys.executable, "-m", "esnsweep", *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=600, **kw)


@pytest.mark.parametrize("args,metric,figure", [
    (["task.source=mackey_glass", "task.free_run=50", "task.washout=50", "task.train=500",
      "task.test=100", "task.length=651"], "valid_steps", "free_run_mackey_glass.png"),
    (["task.source=narma", "task.washout=50", "task.train=500", "task.test=200",
      "task.length=750"], "nrmse", "predictions_narma.png"),
    (["task.source=memory", "task.washout=30", "task.train=600", "task.test=200",
      "task.length=830", "task.memory.max_delay=30", "task.normalisation=none"],
     "memory_capacity", "memory_memory.png"),
    (["task.source=waveforms", "task.washout=5", "task.shuffle=true",
      "task.waveforms.sequences=80", "task.waveforms.length=30"], "accuracy",
     "confusion_waveforms.png"),
])
def test_each_objective_end_to_end_from_the_command_line(tmp_path, args, metric, figure):
    r = cli("sweep=series", *QUICK, *args, "output_dir=out", "report_dir=rep", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    df = pd.read_parquet(tmp_path / "out")
    assert len(df) == 4 and (df["status"] == "ok").all() and df[metric].notna().all()
    assert set(df["source"]) == {args[0].split("=")[1]}
    html = (tmp_path / "rep" / "index.html").read_text()
    assert figure in html and (tmp_path / "rep" / figure).stat().st_size > 5000


def test_memory_capacity_is_at_most_n_and_near_n_for_an_orthogonal_linear_reservoir():
    """MC <= N for i.i.d. input; a linear reservoir with an orthogonal W and a small input
    holds nearly N (Jaeger 2001; here N = 20, spectral radius 0.95, delays to 100: 19.3):
    the engine's core functions on such a network, then the engine's own random networks."""
    cfg = config.validate(config.compose([
        "sweep=series", "task.source=memory", "task.normalisation=none", "task.washout=200",
        "task.train=4000", "task.test=2000", "task.length=6200", "task.memory.max_delay=100",
        "grid.n_units=[20]", "grid.input_scaling=[1e-4]", "esn.readout=pinv",
        "grid.ridge=[0.0]"]))
    data = task_mod.build(cfg.task, 0)
    s = settings_for(cfg.esn, data, 20, feedback=False)
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(20, 20)))
    weights = esn.Weights(w=jnp.asarray(0.95 * q), w_fb=jnp.zeros((20, 100)),
                          w_in=jnp.asarray(np.random.default_rng(1).uniform(-1e-4, 1e-4,
                                                                             (20, 1))),
                          w_bias=jnp.zeros(20), raw_radius=jnp.float64(1.0),
                          redraws=jnp.int32(0), overflow=jnp.bool_(False))
    params = esn.NetworkParams(jnp.zeros(2, jnp.uint32), jnp.int32(20), *(jnp.float64(v) for v in
                               (1.0, 0.95, 0.0, 1e-4, 0.0, 1.0, 0.0, 0.0)))
    sh = sequences_shared(data)
    states = sequences.harvest(weights, params, sh, s)
    flat = states.reshape(-1, 20)
    w_out, b_out, _ = sequences.fit(flat[sh.train_rows], sh.train_targets, 20, s, 0.0)
    pred = flat[sh.test_rows] @ w_out.T + b_out
    mc = float(jnp.sum(sequences.regression_metrics(pred, sh.test_targets)[4]))
    assert 18.5 < mc <= 20.5, mc
    rows = esnsweep.sweep(source="memory", task={"normalisation": "none", "washout": 100,
                                                 "train": 2000, "test": 1000, "length": 3100,
                                                 "memory": {"max_delay": 60}},
                          grid={"n_units": [10, 20], "spectral_radius": [0.5, 0.9, 1.0],
                                "input_scaling": [0.1], "leak_rate": [1.0], "replicates": 3,
                                "input_bias": [0.0],
                                "ridge": [1e-10]})
    assert (rows["memory_capacity"] <= rows["n_units"] + 0.5).all()
    assert rows.groupby("n_units")["memory_capacity"].max().is_monotonic_increasing


def test_classification_of_a_separable_set_and_of_shuffled_labels(tmp_path):
    rng = np.random.default_rng(0)
    s, t = 120, 25
    labels = rng.integers(0, 3, s)
    # The classes' means at the corners of a triangle: linearly separable in the input.
    corners = np.array([[1.0, 0.0], [-0.5, 0.87], [-0.5, -0.87]])
    x = corners[labels][:, None, :] + rng.normal(0, 0.3, (s, t, 2))
    np.savez(tmp_path / "sep.npz", inputs=x, labels=labels)
    np.savez(tmp_path / "shuf.npz", inputs=x, labels=rng.permutation(labels))
    g = {"n_units": [30], "spectral_radius": [0.9], "leak_rate": [0.5], "input_scaling": [1.0],
         "input_bias": [0.0], "replicates": 4, "ridge": [1e-6]}
    task = {"washout": 2, "state": "mean", "shuffle": True}
    sep = esnsweep.sweep(data=str(tmp_path / "sep.npz"), task=task, grid=g)
    assert sep["objective"].eq("classify").all() and (sep["accuracy"] >= 0.95).all()
    shuf = esnsweep.sweep(data=str(tmp_path / "shuf.npz"), task=task, grid=g)
    assert abs(shuf["accuracy"].mean() - 1 / 3) < 0.17  # about chance


@pytest.mark.long
def test_sigkill_then_the_same_command_is_bit_identical(tmp_path):
    args = ["sweep=series", "task.source=narma", "task.washout=50", "task.train=600",
            "task.test=200", "task.length=850", "grid.replicates=3", "grid.n_units=[20,40]",
            "chunk_size=6", "batch_size=6", "progress=false", "workers=1", "report=false"]
    ref = cli(*args, "output_dir=ref", cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr
    p = subprocess.Popen([sys.executable, "-m", "esnsweep", *args, "output_dir=out"],
                         cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.time()
    while time.time() - t0 < 120 and len(list((tmp_path / "out").glob("part-*.parquet"))) < 2:
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.communicate()
    assert 0 < len(pd.read_parquet(tmp_path / "out")) < len(pd.read_parquet(tmp_path / "ref"))
    r = cli(*args, "output_dir=out", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    pd.testing.assert_frame_equal(esnsweep.load_results(tmp_path / "out"),
                                  esnsweep.load_results(tmp_path / "ref"), check_exact=True)


def test_the_data_file_is_the_identity_and_rebuild_refuses_a_changed_one(tmp_path):
    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, 900)
    np.savez(tmp_path / "mine.npz", inputs=u, targets=np.roll(u, 2))
    args = ["sweep=series", "task.data=mine.npz", "task.washout=50", "grid.replicates=1",
            "grid.input_bias=[0.0]",
            "progress=false", "workers=1", "report=false"]
    r = cli(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    (folder,) = [p for p in (tmp_path / "results").iterdir() if not p.name.endswith(".esnsweep")]
    assert "task.data=mine.npz_" in folder.name  # the file's name and digest
    df = esnsweep.load_results(folder)
    sha = df["data_sha256"].iloc[0]
    assert len(sha) == 64 and (df["data_path"] == str((tmp_path / "mine.npz").resolve())).all()
    assert json.loads(df["task_config"].iloc[0])["data"] == "mine.npz"
    os.chdir(tmp_path)
    try:
        net = esnsweep.rebuild(df.iloc[0])  # the file as it was: fine
        assert net.W.shape == (100, 100)
        np.savez(tmp_path / "mine.npz", inputs=u[::-1], targets=np.roll(u, 2))
        with pytest.raises(esnsweep.ConfigError, match="has changed since this row"):
            esnsweep.rebuild(df.iloc[0])
    finally:
        os.chdir(os.path.dirname(__file__))
    r = cli(*args, cwd=tmp_path)  # another content: another folder, never a mix
    assert r.returncode == 0, r.stderr
    folders = [p for p in (tmp_path / "results").iterdir() if not p.name.endswith(".esnsweep")]
    assert len(folders) == 2


def test_a_search_maximises_accuracy_and_best_reruns_a_data_network(tmp_path):
    rng = np.random.default_rng(1)
    labels = rng.integers(0, 2, 60)
    x = np.where(labels[:, None, None] == 1, 1.0, -1.0) * np.sin(
        np.arange(20)[None, :, None] / 3) + rng.normal(0, 0.5, (60, 20, 1))
    np.savez(tmp_path / "two.npz", inputs=x, labels=labels)
    args = ["sweep=series", "task.data=two.npz", "task.washout=2", "task.shuffle=true",
            "search=optuna", "search.objective=accuracy", "search.trials=8", "search.batch=4",
            "grid.spectral_radius={low: 0.3, high: 1.3}", "grid.leak_rate=[1.0]",
            "grid.input_scaling=[1.0]", "grid.n_units=[20]", "grid.replicates=1",
            "progress=false", "report=false", "output_dir=search"]
    r = cli(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "best accuracy" in r.stdout + r.stderr
    from esnsweep.runtime import schema

    cfg = config.validate(config.compose([a for a in args if not a.startswith("task.data")]
                                         + [f"task.data={tmp_path / 'two.npz'}"]))
    assert cfg.search["direction"] == "maximize"
    assert schema.resolve_direction("nrmse", "auto") == "minimize"
    best = subprocess.run([sys.executable, "-m", "esnsweep.cli.best", "search", "--top", "1"],
                          cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300)
    assert best.returncode == 0, best.stderr
    head, line = best.stdout.strip().splitlines()[:2]
    assert "accuracy=" in head and "data_sha256=" in head
    assert "task.data=" in line and str((tmp_path / "two.npz").resolve()) in line
    df = esnsweep.load_results(tmp_path / "search")
    top = df.loc[df["accuracy"].idxmax()]
    again = cli(*shlex.split(line)[1:], "output_dir=again", "progress=false", "report=false",
                cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    (row,) = esnsweep.load_results(tmp_path / "again").itertuples()
    assert row.accuracy == top["accuracy"] and row.rng_stream == top["rng_stream"]


def test_a_reservoir_too_large_for_the_budget_is_one_line(tmp_path):
    r = cli("sweep=series", "task.source=narma", "grid.n_units=[2000]", "grid.replicates=1",
            "memory_budget_mb=64", "output_dir=out", cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "memory_budget_mb=64 is too small for one batch of 1 networks of 2048 units" in r.stderr
    assert not (tmp_path / "out").exists()


def test_a_dataframe_a_design_and_a_multirun_with_shards_on_a_data_task(tmp_path):
    """The data task through the other ways in: a DataFrame from Python, a Sobol' design,
    and a multirun over a grid axis and a task key with two shard jobs per batched job."""
    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, 1200)
    df = pd.DataFrame({"u": u, "v": rng.uniform(-1, 1, 1200), "y": np.roll(u, 4)})
    rows = esnsweep.sweep(data=df, task={"input_columns": ["u", "v"], "target_columns": ["y"],
                                         "washout": 50},
                          grid={"n_units": [20], "spectral_radius": [0.9], "leak_rate": [1.0],
                                "input_scaling": [0.5], "input_bias": [0.0], "replicates": 2})
    assert len(rows) == 2 and (rows["nrmse"] < 0.9).all()  # better than the mean
    design = esnsweep.sweep(source="narma", task={"washout": 50, "train": 400, "test": 100,
                                                  "length": 550},
                            grid={"design": "sobol", "samples": 8, "replicates": 1,
                                  "n_units": [20], "input_bias": [0.0],
                                  "spectral_radius": {"low": 0.5, "high": 1.3},
                                  "leak_rate": {"low": 0.2, "high": 1.0, "log": True}})
    assert len(design) == 8 and design["spectral_radius"].nunique() == 8
    r = cli("-m", "sweep=series", "task.source=narma", "task.washout=50", "task.train=400",
            "task.test=100", "task.length=550", "grid.n_units=[20]", "grid.input_bias=[0.0]",
            "grid.leak_rate=[1.0]", "grid.input_scaling=[0.5]", "grid.replicates=2",
            "grid.spectral_radius=0.6,1.0", "task.normalisation=standard,minmax",
            "hydra.sweeper.shards=2", "progress=false", "report=false", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 batched job(s), 4 shard job(s)" in r.stdout + r.stderr
    from conftest import results_in

    folders = results_in(tmp_path / "results")
    assert len(folders) == 2
    for f in folders:
        out = esnsweep.load_results(f)
        assert len(out) == 4 and sorted(out["spectral_radius"].unique()) == [0.6, 1.0]


def test_sweep_over_arrays_into_a_folder_resumes_and_the_same_arrays_are_the_same_data(tmp_path):
    u = np.random.default_rng(3).uniform(-1, 1, 800)
    g = {"n_units": [20], "spectral_radius": [0.8, 1.0], "leak_rate": [1.0],
         "input_scaling": [0.5], "input_bias": [0.0], "replicates": 2}
    first = esnsweep.sweep(inputs=u, targets=np.roll(u, 2), grid=g, task={"washout": 40},
                           output_dir=tmp_path / "arrays", overrides=["progress=false"])
    again = esnsweep.sweep(inputs=u.copy(), targets=np.roll(u, 2), grid=g,
                           task={"washout": 40}, output_dir=tmp_path / "arrays",
                           overrides=["progress=false"])
    pd.testing.assert_frame_equal(first, again, check_exact=True)
    runs = esnsweep.runtime.store.read_index(tmp_path / "arrays")["runs"]
    assert sum(r.get("computed", 0) for r in runs if not r.get("in_worker")) == 4
    with pytest.raises(esnsweep.ConfigError, match="exactly one of inputs=ARRAYS"):
        esnsweep.sweep(inputs=u, source="narma")
