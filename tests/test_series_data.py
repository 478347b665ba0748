"""The data task's files and their mistakes: every format and shape read into the same
sequences, the splits and the normalisation (fitted on the training part only), and every
bad-data case one line, exit 2, nothing written."""

import numpy as np
import pandas as pd
import pytest
from conftest import esnsweep_in_process

from esnsweep.core.taskdata import TEST, TRAIN, WASHOUT
from esnsweep.runtime import config
from esnsweep.studies.series import data as data_mod
from esnsweep.studies.series import task as task_mod


def _task(**over):
    cfg = config.validate(config.compose(["sweep=series", "task.source=narma"]))
    t = {**cfg.task, "source": None, **over}
    return t


def test_every_format_gives_the_same_sequences(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 2))
    y = x[:, :1] * 2 + 1
    np.save(tmp_path / "one.npy", np.column_stack([x, y]))
    np.savez(tmp_path / "one.npz", inputs=x, targets=y)
    pd.DataFrame({"a": x[:, 0], "b": x[:, 1], "y": y[:, 0]}).to_csv(tmp_path / "one.csv",
                                                                  index=False)
    pd.DataFrame({"a": x[:, 0], "b": x[:, 1], "y": y[:, 0]}).to_parquet(tmp_path / "one.parquet")
    built = {}
    for name, cols in (("one.npy", ["2"]), ("one.npz", None), ("one.csv", ["y"]),
                       ("one.parquet", ["y"])):
        t = _task(data=str(tmp_path / name), target_columns=cols, washout=20)
        built[name] = task_mod.build(t, 0)
    ref = built["one.npz"]
    for name, d in built.items():
        # A CSV holds the numbers as text, and a column picked from a wider array is
        # normalised over a strided view: equal to the last digit or two.
        tol = 1e-13
        np.testing.assert_allclose(d.inputs, ref.inputs, rtol=tol, atol=tol, err_msg=name)
        np.testing.assert_allclose(d.targets, ref.targets, rtol=tol, atol=tol, err_msg=name)
        np.testing.assert_array_equal(d.role, ref.role, err_msg=name)
    # One series split in time: washout, then 80 % of the rest to train, the rest to test.
    r = ref.role[0]
    assert (r[1:21] == WASHOUT).all() and (r[21:245] == TRAIN).all() and (r[245:] == TEST).all()


def test_sequences_ragged_padded_and_from_a_table_agree(tmp_path):
    rng = np.random.default_rng(1)
    lengths = [40, 55, 30, 60, 45]
    seqs = [rng.normal(size=(n, 1)) for n in lengths]
    labels = np.array([0, 1, 0, 1, 1])
    np.savez(tmp_path / "cat.npz", inputs=np.concatenate(seqs), lengths=lengths, labels=labels)
    padded = np.full((5, 60, 1), np.nan)  # padding beyond lengths is never read
    for i, s in enumerate(seqs):
        padded[i, : len(s)] = s
    np.savez(tmp_path / "pad.npz", inputs=padded, lengths=lengths, labels=labels)
    table = pd.concat([pd.DataFrame({"id": f"s{i}", "x": s[:, 0], "cls": labels[i]})
                       for i, s in enumerate(seqs)])
    table.to_csv(tmp_path / "seq.csv", index=False)
    a = task_mod.build(_task(data=str(tmp_path / "cat.npz"), washout=5, train=3), 0)
    b = task_mod.build(_task(data=str(tmp_path / "pad.npz"), washout=5, train=3), 0)
    c = task_mod.build(_task(data=str(tmp_path / "seq.csv"), washout=5, train=3,
                             sequence_column="id", label_column="cls"), 0)
    for d in (b, c):
        np.testing.assert_array_equal(d.inputs, a.inputs)
        np.testing.assert_array_equal(d.role, a.role)
        np.testing.assert_array_equal(d.labels, a.labels)
    assert a.objective == "classify" and a.n_classes == 2
    assert list(a.sequence_roles()) == [TRAIN, TRAIN, TRAIN, TEST, TEST]
    # (S, T, F) of one length: S sequences.
    np.save(tmp_path / "three.npy", rng.normal(size=(4, 50, 2)))
    d = task_mod.build(_task(data=str(tmp_path / "three.npy"), washout=5, train=3), 0)
    assert d.n_sequences == 4 and d.extra["objective"] == "forecast"


def test_a_files_own_test_arrays_are_the_test_part(tmp_path):
    rng = np.random.default_rng(2)
    np.savez(tmp_path / "own.npz", inputs=rng.normal(size=(3, 40, 1)),
             targets=rng.normal(size=(3, 40, 1)), test_inputs=rng.normal(size=(2, 40, 1)),
             test_targets=rng.normal(size=(2, 40, 1)))
    d = task_mod.build(_task(data=str(tmp_path / "own.npz"), washout=4), 0)
    assert d.n_sequences == 5 and list(d.sequence_roles()) == [TRAIN] * 3 + [TEST] * 2
    with pytest.raises(data_mod.DataError, match="has its own test arrays"):
        task_mod.build(_task(data=str(tmp_path / "own.npz"), washout=4, train=2), 0)


def test_normalisation_is_fitted_on_the_training_part_only(tmp_path):
    """A series whose test part sits far from its training part: standardised with the
    training steps' mean and SD, so the test part stays far (leakage would pull it in)."""
    rng = np.random.default_rng(3)
    u = np.concatenate([rng.normal(0, 1, 500), rng.normal(50, 5, 200)])
    y = 3 * u + 7
    np.savez(tmp_path / "shift.npz", inputs=u, targets=y)
    d = task_mod.build(_task(data=str(tmp_path / "shift.npz"), washout=0, train=500), 0)
    train, test = d.role[0] == TRAIN, d.role[0] == TEST
    x = d.inputs[0, :, 0]
    assert abs(x[train].mean()) < 1e-12 and abs(x[train].std() - 1) < 1e-12
    assert x[test].mean() > 30  # the test part was not part of the fit
    np.testing.assert_allclose(d.target_scale, [3 * u[:500].std()], rtol=1e-12)
    m = task_mod.build(_task(data=str(tmp_path / "shift.npz"), washout=0, train=500,
                             normalisation="minmax"), 0)
    xm = m.inputs[0, :, 0]
    assert xm[m.role[0] == TRAIN].min() == -1 and xm[m.role[0] == TRAIN].max() == 1
    assert xm[m.role[0] == TEST].min() > 1


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad")
    rng = np.random.default_rng(4)
    (root / "empty.csv").write_bytes(b"")
    (root / "header.csv").write_text("a,b\n")
    np.save(root / "nan.npy", np.r_[rng.normal(size=20), np.nan, rng.normal(size=20)])
    np.save(root / "rank4.npy", rng.normal(size=(2, 3, 4, 5)))
    np.savez(root / "mismatch.npz", inputs=rng.normal(size=100), targets=rng.normal(size=90))
    np.savez(root / "short.npz", inputs=rng.normal(size=50), targets=rng.normal(size=50))
    np.save(root / "pickle.npy", np.array([np.arange(3), np.arange(4)], dtype=object),
            allow_pickle=True)
    np.savez(root / "typo.npz", input=rng.normal(size=50))
    pd.DataFrame({"time": range(300), "x": rng.normal(size=300), "y": rng.normal(size=300),
                  "note": ["a"] * 300}).to_csv(root / "cols.csv", index=False)
    np.savez(root / "floatlabels.npz", inputs=rng.normal(size=(6, 20, 1)),
             labels=np.array([0, 1, 0.5, 1, 0, 1]))
    np.savez(root / "unseen.npz", inputs=rng.normal(size=(6, 20, 1)),
             labels=np.array([0, 0, 0, 0, 0, 1]))
    (root / "notes.txt").write_text("x\n")
    return root


@pytest.mark.parametrize("args,fragment", [
    (["task.data=missing.csv"], "task.data='missing.csv': no such file"),
    (["task.data=notes.txt"], "has the extension '.txt'; allowed: .npy, .npz, .csv, .parquet"),
    (["task.data=empty.csv"], "is empty"),
    (["task.data=header.csv"], "holds no rows"),
    (["task.data=nan.npy"], "the array[20, 0] is NaN; allowed: finite numbers"),
    (["task.data=rank4.npy"], "has shape (2, 3, 4, 5); allowed: (T,) or (T, F)"),
    (["task.data=mismatch.npz"], "inputs has 100 steps and targets 90"),
    (["task.data=short.npz"], "too short for task.washout=100"),
    (["task.data=pickle.npy"], "object array (a pickle)"),
    (["task.data=typo.npz"], "holds an array 'input'; did you mean 'inputs'?"),
    (["task.data=cols.csv", "task.target_columns=[z]"], "names 'z', which is not a column"),
    (["task.data=cols.csv", "task.target_columns=[yy]"], "did you mean 'y'?"),
    (["task.data=cols.csv", "task.input_columns=[x,note]", "task.target_columns=[y]"],
     "column 'note' is not numeric (row 0: 'a')"),
    (["task.data=floatlabels.npz", "task.washout=2"], "labels[2] = 0.5 is not an integer"),
    (["task.data=unseen.npz", "task.washout=2"], "class 1 is in the test part but never in training"),
    (["task.source=narma", "task.data=cols.csv"], "needs exactly one of task.data"),
    (["task.source=logistic"], "task.source='logistic' is not one of"),
    (["task.source=narma", "grid.input_scaling=0"], "the reservoir would never see its input"),
    (["task.source=waveforms", "grid.feedback_range=0.1"], "a sequence's label is no signal"),
    (["task.source=narma", "task.free_run=50"], "needs task.objective=forecast"),
    (["task.source=mso", "task.objective=regress"], "which has no targets"),
])
def test_bad_data_is_one_line_exit_2_nothing_written(bad, args, fragment, tmp_path):
    import shutil

    for f in bad.iterdir():
        shutil.copy(f, tmp_path / f.name)
    before = sorted(p.name for p in tmp_path.iterdir())
    r = esnsweep_in_process("sweep=series", "grid.replicates=1", "progress=false", *args,
                            cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stdout + r.stderr
    assert lines[0].startswith("esnsweep: error: ") and fragment in lines[0], lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
