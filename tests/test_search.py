"""The batched Optuna search: storage and parquet agree, a killed search resumes without
evaluating a trial twice or losing one, and its rows are the networks evaluate() gives."""

import os
import signal
import subprocess
import sys

import numpy as np
import optuna
import pandas as pd
import pytest
from conftest import FAST, esnsweep_process

import esnsweep
from esnsweep.core import engine
from esnsweep.runtime import search

SPACE = ["search=optuna", "grid.spectral_radius={low: 0.2, high: 1.4}",
         "grid.feedback_range={low: 1e-12, high: 0.1, log: true}", "grid.n_units=[8,12]",
         "grid.replicates=2"]


def _study(cfg):
    return optuna.load_study(study_name=search.study_name(cfg), storage=search.open_storage(cfg))


def _check_agreement(cfg, trials):
    """Every trial is in the storage once, COMPLETE, with the value its parquet rows give."""
    study = _study(cfg)
    states = [t.state for t in study.trials]
    assert len(study.trials) == trials and set(states) == {optuna.trial.TrialState.COMPLETE}
    rows = esnsweep.load_results(cfg.output_dir)
    assert len(rows) == trials * cfg.grid["replicates"]
    assert rows["network_id"].is_unique
    assert sorted(rows["trial_number"].unique()) == list(range(trials))
    values = search.trial_values(rows, cfg.search["objective"], cfg.search["direction"])
    for t in study.trials:
        assert values[t.number] == t.value
        got = rows[rows["trial_number"] == t.number].iloc[0]
        for name, v in t.params.items():
            assert got[name] == v
    return study, rows


def _engine_dies_at(monkeypatch, call: int):
    """``Engine.run`` raises RuntimeError("killed") at its ``call``-th call (a round's engine
    job), as a kill before that round's part; the returned function undoes it."""
    real_run, calls = engine.Engine.run, {"n": 0}

    def dies(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == call:
            raise RuntimeError("killed")
        return real_run(self, *a, **k)

    monkeypatch.setattr(engine.Engine, "run", dies)
    return lambda: monkeypatch.setattr(engine.Engine, "run", real_run)


def test_search_storage_and_parquet_agree_and_rows_are_evaluate_rows(cfg_factory):
    cfg = cfg_factory(*SPACE, "search.trials=20", "search.batch=8")
    summary = search.run(cfg, log=lambda *_: None)
    assert summary["rounds"] == 3 and summary["computed"] == 40
    # where the study is kept is not part of what it computes
    moved = cfg_factory(*SPACE, "search.trials=20", "search.batch=8",
                        "search.study_name=elsewhere")
    assert moved.identity() == cfg.identity()
    study, rows = _check_agreement(cfg, 20)
    from esnsweep.runtime import studies

    data = studies.task_data(cfg)
    assert set(search.objective_columns(cfg, data)) <= set(rows.columns)  # every objective is
    assert all(pd.api.types.is_numeric_dtype(rows[c])                     # a numeric column
               for c in search.objective_columns(cfg, data))
    assert summary["best_value"] == study.best_value == rows.groupby(
        "trial_number")["nrmse"].median().min()
    # TPE after its random start-up picks other points than the first round
    assert rows["spectral_radius"].between(0.2, 1.4).all()
    assert rows["feedback_range"].between(1e-12, 0.1).all()
    # The same networks through the Python API's evaluate: bit for bit.
    cols = ["network_id", "rng_stream", "spectral_radius", "feedback_range", "n_units",
            "replicate"]
    again = esnsweep.evaluate(rows[cols], task="motor_primitives", overrides=FAST)
    np.testing.assert_array_equal(again["nrmse"].to_numpy(), rows["nrmse"].to_numpy())
    # A rerun of the finished search computes nothing.
    assert search.run(cfg, log=lambda *_: None)["computed"] == 0


@pytest.mark.parametrize("named", [False, True], ids=["default-journal", "named-journal"])
def test_interrupted_between_write_and_tell_or_before_write_resumes(cfg_factory, monkeypatch,
                                                                    tmp_path, named):
    """A round written but not told (killed after its part), and trials asked but not
    evaluated (killed before it): the rerun tells the first from their rows and evaluates
    the second with their stored parameters. The default journal writes a round's tells
    together, so a kill among them leaves the whole round RUNNING; a journal named by
    search.storage is written one tell at a time."""
    where = [f"search.storage={tmp_path / 'named.journal'}"] if named else []
    cfg = cfg_factory(*SPACE, "search.trials=24", "search.batch=8", "search.sampler=random",
                      *where)
    told = {"n": 0}
    storage_class = optuna.storages.JournalStorage  # both journals are one
    assert isinstance(search.open_storage(cfg), storage_class)
    real_tell = storage_class.set_trial_state_values

    def tell_then_die(self, trial_id, state, *a, **k):  # the storage's tell
        told["n"] += state == optuna.trial.TrialState.COMPLETE
        if told["n"] == 10:  # the second round's second trial
            raise RuntimeError("killed")
        return real_tell(self, trial_id, state, *a, **k)

    monkeypatch.setattr(storage_class, "set_trial_state_values", tell_then_die)
    with pytest.raises(RuntimeError, match="killed"):
        search.run(cfg, log=lambda *_: None)
    monkeypatch.setattr(storage_class, "set_trial_state_values", real_tell)
    running = _study(cfg).get_trials(states=(optuna.trial.TrialState.RUNNING,))
    assert len(running) == (7 if named else 8)  # written, not told

    real_run = engine.Engine.run
    calls = {"n": 0}

    def run_then_die(self, *a, **k):
        calls["n"] += 1
        raise RuntimeError("killed before the write")

    monkeypatch.setattr(engine.Engine, "run", run_then_die)
    with pytest.raises(RuntimeError, match="before the write"):
        search.run(cfg, log=lambda *_: None)
    monkeypatch.setattr(engine.Engine, "run", real_run)
    st = _study(cfg)
    asked = st.get_trials(states=(optuna.trial.TrialState.RUNNING,))
    assert len(asked) == 8 and len(st.trials) == 24  # round 3 asked, never evaluated

    before = len(esnsweep.load_results(cfg.output_dir))
    summary = search.run(cfg, log=lambda *_: None)
    assert summary["computed"] == 16 and before == 32  # only round 3's trials computed
    _check_agreement(cfg, 24)


def test_a_batch_tpe_search_killed_and_resumed_is_the_uninterrupted_one(cfg_factory,
                                                                        tmp_path, monkeypatch):
    """A round's proposals depend only on the seed, the round's first trial number and the
    completed trials: a search killed before its third round's part is written, then run
    again, writes the very rows and study of one that ran through."""
    opts = [*SPACE, "search.trials=32", "search.batch=8"]
    whole = cfg_factory(*opts, f"output_dir={tmp_path / 'whole'}")
    cut = cfg_factory(*opts, f"output_dir={tmp_path / 'cut'}")
    assert whole.search["sampler"] == "batch_tpe"  # the default
    search.run(whole, log=lambda *_: None)
    revive = _engine_dies_at(monkeypatch, 3)
    with pytest.raises(RuntimeError, match="killed"):
        search.run(cut, log=lambda *_: None)
    revive()
    assert search.run(cut, log=lambda *_: None)["computed"] == 2 * 8 * 2  # rounds 3 and 4
    a, b = (_check_agreement(c, 32)[1].sort_values("network_id", ignore_index=True)
            for c in (whole, cut))
    pd.testing.assert_frame_equal(a, b)
    # The default journal is Optuna's file: Optuna's own backend reads the same study.
    from optuna.storages.journal import JournalFileBackend

    plain = optuna.load_study(study_name=search.study_name(cut), storage=(
        optuna.storages.JournalStorage(JournalFileBackend(search.storage_url(cut)))))
    assert [(t.number, t.params, t.value) for t in plain.trials] == [
        (t.number, t.params, t.value) for t in _study(whole).trials]


def test_a_held_round_is_not_written_over_another_writers_lines(tmp_path):
    """Trial ids follow the journal's line order, so a round held while another process
    appended is refused with one line and not written."""
    from optuna.storages.journal import JournalFileBackend
    from optuna.trial import TrialState

    from esnsweep.runtime.journal import RoundJournal
    from esnsweep.runtime.store import StoreError

    path = str(tmp_path / "optuna.journal")
    ours = RoundJournal(path)
    sid = ours.create_new_study([optuna.study.StudyDirection.MINIMIZE], "mine")
    with ours.round():
        for _ in range(3):
            ours.create_new_trial(sid)
    lines = open(path).read().count("\n")
    other = optuna.storages.JournalStorage(JournalFileBackend(path))
    assert len(other.get_all_trials(sid)) == 3
    with pytest.raises(StoreError, match="another process wrote to .* while this search"):
        with ours.round():
            ours.set_trial_state_values(0, TrialState.COMPLETE, [1.0])
            other.create_new_trial(sid)  # another writer, meanwhile
    assert open(path).read().count("\n") == lines + 1  # its line only
    fresh = optuna.storages.JournalStorage(JournalFileBackend(path))
    assert [t.state for t in fresh.get_all_trials(sid)] == [TrialState.RUNNING] * 4


def test_sigkill_during_a_search_then_the_same_command_finishes_it(tmp_path):
    args = [sys.executable, "-m", "esnsweep", *FAST, *SPACE, "search.trials=64",
            "search.batch=8", "output_dir=out"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = esnsweep_process(args[3:], tmp_path, fault="KILL@2")  # right after round 2's part
    p.communicate(timeout=600)
    assert p.returncode == -signal.SIGKILL
    parts = len(list((tmp_path / "out").glob("part-*")))
    assert parts == 2  # killed mid-search, rounds 3-8 not written
    r = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    assert "resuming the search" in r.stderr + r.stdout
    from esnsweep.runtime import config

    cfg = config.validate(config.compose([*FAST, *SPACE, "search.trials=64", "search.batch=8",
                                          f"output_dir={tmp_path / 'out'}"]))
    _check_agreement(cfg, 64)


def test_a_study_kept_in_sqlite_by_an_earlier_esnsweep_resumes_there(cfg_factory, tmp_path,
                                                                     monkeypatch):
    """A results folder whose search began in ``optuna.sqlite3`` (the default before the
    journal) goes on in that file: no journal appears, the done trials are not redone."""
    from esnsweep.runtime import store

    out = tmp_path / "legacy"
    legacy = store.record_dir(out) / store.LEGACY_SEARCH_STORAGE
    legacy.parent.mkdir(parents=True)
    opts = [*SPACE, "search.trials=16", "search.batch=8", "search.sampler=random",
            f"output_dir={out}"]
    revive = _engine_dies_at(monkeypatch, 2)
    with pytest.raises(RuntimeError, match="killed"):
        search.run(cfg_factory(*opts, f"search.storage=sqlite:///{legacy}"), log=lambda *_: None)
    revive()
    cfg = cfg_factory(*opts)
    assert search.storage_url(cfg) == f"sqlite:///{legacy}"
    summary = search.run(cfg, log=lambda *_: None)
    assert summary["computed"] == 16  # round 2's 8 trials x 2 replicates, round 1 kept
    assert not (legacy.parent / store.SEARCH_STORAGE).exists()
    _check_agreement(cfg, 16)


def test_a_journal_file_named_by_search_storage_holds_the_study(cfg_factory, tmp_path):
    path = tmp_path / "studies" / "mine.journal"
    cfg = cfg_factory(*SPACE, "search.trials=8", "search.batch=8", "search.sampler=random",
                      f"search.storage={path}")
    summary = search.run(cfg, log=lambda *_: None)
    assert summary["storage"] == str(path) and path.stat().st_size > 0
    assert set(summary["stage_s"]) == {"setup", "storage", "sampler", "engine", "rows"}
    _check_agreement(cfg, 8)


@pytest.mark.parametrize("override,fragment", [
    ("search.trials=0", "search.trials=0 must be an integer >= 1"),
    ("search.sampler=gp", "search.sampler='gp' is not one of batch_tpe, tpe, cmaes, random, qmc"),
    ("search.direction=down", "search.direction='down' is not one of minimize, maximize"),
    ("grid.design=sobol", "grid.design=sobol with search=optuna"),
    ("shard=0/2", "shard='0/2' with search=optuna"),
    ("search.storage=foo://bar", "search.storage='foo://bar' is not a database URL"),
    ("search.storage=.", "search.storage='.' is a folder; allowed: a journal file's path"),
])
def test_bad_search_values_have_one_line_messages(cfg_factory, override, fragment):
    with pytest.raises(esnsweep.ConfigError) as e:
        cfg_factory(*SPACE, override)
    assert fragment in str(e.value) and "\n" not in str(e.value)


def test_unknown_objective_is_refused_before_anything_is_written(cfg_factory):
    cfg = cfg_factory(*SPACE, "search.objective=accuracy")
    with pytest.raises(esnsweep.ConfigError, match="search.objective='accuracy' is not a metric"):
        search.run(cfg, log=lambda *_: None)
    assert not cfg.output_dir.exists()


@pytest.mark.parametrize("extra,fragment", [
    (["search.objective=nrmsee", "dry_run=true"], "search.objective='nrmsee' is not a metric"),
    (["-m", "hydra.sweeper.shards=2", "dry_run=true"], "hydra.sweeper.shards=2 with search"),
    (["grid.input_scaling=0.5"], "task motor_primitives has no input"),
])
def test_search_mistakes_found_before_anything_is_written(tmp_path, extra, fragment):
    r = subprocess.run([sys.executable, "-m", "esnsweep", *SPACE, *extra], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and fragment in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and list(tmp_path.iterdir()) == []


def test_search_keys_without_a_search_are_refused(cfg_factory):
    with pytest.raises(esnsweep.ConfigError, match="search.trials=5 is set but no search runs"):
        cfg_factory("search.trials=5")


def test_trial_value_counts_diverged_networks_as_worst():
    rows = pd.DataFrame({"trial_number": [0, 0, 0, 1, 1], "status": ["ok", "diverged",
                                                                     "diverged", "ok", "ok"],
                         "nrmse": [0.1, np.nan, 5.0, 0.2, 0.4]})
    v = search.trial_values(rows, "nrmse", "minimize")
    assert v[0] == np.inf and v[1] == pytest.approx(0.3)
    assert search.trial_values(rows, "nrmse", "maximize")[0] == -np.inf
