"""The simulated arena and the scripted teacher of the navigation study
(docs/science/navigation.md §C3-C4)."""

import colorsys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from esnsweep.studies.navigation import arena, demonstrations
from conftest import ControllerNet


def _state(x, y, th, bx, by):
    return arena.State(jnp.array([x, y, th]), jnp.array([bx, by]), jnp.zeros(2))


def test_target_coordinate_and_visibility():
    key = jax.random.PRNGKey(0)
    ahead = _state(0.6, 0.6, 0.0, 0.9, 0.6)
    x, vis = arena.target_x(key, ahead)
    assert bool(vis) and abs(float(x)) < 0.1
    left = _state(0.6, 0.6, 0.0, 0.9, 0.7)
    assert float(arena.target_x(key, left)[0]) < -0.3  # left of centre is negative
    behind = _state(0.6, 0.6, 0.0, 0.3, 0.6)
    x, vis = arena.target_x(key, behind)
    assert not bool(vis) and float(x) == arena.INVISIBLE_X


def test_camera_sees_the_red_ball_where_it_is():
    s = _state(0.6, 0.6, 0.0, 0.75, 0.6)
    rgb, hsv, vec = arena.camera(jax.random.PRNGKey(1), s)
    assert rgb.shape == (6, 8, 3) and vec.shape == (144,)
    red = np.asarray(rgb[..., 0] - rgb[..., 1])
    row, col = np.unravel_index(np.argmax(red), red.shape)
    assert col in (3, 4) and red.max() > 0.2  # centred ball, clearly red
    assert np.all((np.asarray(vec) >= 0) & (np.asarray(vec) <= 1))


def test_hsv_matches_colorsys():
    rng = np.random.default_rng(0)
    rgb = rng.uniform(size=(50, 3))
    ours = np.asarray(arena.rgb_to_hsv(jnp.asarray(rgb)))
    ref = np.array([colorsys.rgb_to_hsv(*c) for c in rgb])
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_drive_and_walls():
    key = jax.random.PRNGKey(2)
    s = _state(0.6, 0.6, 0.0, 1.0, 1.0)
    for _ in range(10):
        s = arena.drive(key, s, jnp.array([1.0, 1.0]))
    assert float(s.robot[0]) == pytest.approx(0.6 + 0.08, abs=0.01)  # 1 s at 80 mm/s
    s = _state(1.1, 0.6, 0.0, 0.5, 0.5)
    for _ in range(40):
        s = arena.drive(key, s, jnp.array([1.0, 1.0]))
    assert float(s.robot[0]) <= arena.SIZE - arena.ROBOT_RADIUS + 1e-12
    spin = arena.drive(key, _state(0.6, 0.6, 0.0, 1, 1), jnp.array([-0.5, 0.5]))
    assert float(spin.robot[2]) > 0  # right wheel faster: turns left


def test_infrared_near_and_far():
    near = arena.infrared(jax.random.PRNGKey(3), _state(0.05, 0.6, np.pi, 0.9, 0.9))
    far = arena.infrared(jax.random.PRNGKey(3), _state(0.6, 0.6, 0.0, 0.9, 0.9))
    assert float(near[2]) > 400 and float(near[3]) > 400  # front sensors facing the wall
    assert float(far.max()) < 60


def test_demonstrations_are_reproducible_and_teach_the_task(tmp_path):
    a = demonstrations.demonstration(1, 300)
    b = demonstrations.demonstration(1, 300)
    assert demonstrations.checksum(a) == demonstrations.checksum(b)
    assert a["hsv"].shape == (300, 144) and a["command"].shape == (300, 2)
    assert a["episode_end"].sum() >= 3  # the teacher reaches the ball again and again
    hist = demonstrations.target_histogram(a)
    assert hist[3:5].sum() > 0.5 * hist.sum()  # Fig. 6: mostly centred
    digest = demonstrations.save(a, tmp_path / "log.npz")
    assert demonstrations.checksum(demonstrations.load(tmp_path / "log.npz")) == digest
    data = dict(np.load(tmp_path / "log.npz"))
    data["x"] = data["x"] + 1.0
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(ValueError, match="does not match its checksum"):
        demonstrations.load(tmp_path / "bad.npz")


def test_offline_learners_fit_a_learnable_mapping():
    from esnsweep.studies.navigation import offline as navigation

    rng = np.random.default_rng(0)
    u = rng.uniform(size=(300, 144))
    d = np.tanh(np.stack([u[:, :3].sum(1) - 1.5, u[:, 3:6].sum(1) - 1.5], 1)) * 0.5
    train, test = (u[:200], d[:200]), (u[200:], d[200:])
    base = float(np.mean((d[200:] - d[:200].mean(0)) ** 2))
    tr, te = navigation.perceptron(jax.random.PRNGKey(0), train, test, epochs=30)
    assert te < 0.5 * base
    tr, te = navigation.mpl_approx(np.random.default_rng(1), train, test)
    assert np.isfinite(tr) and np.isfinite(te) and tr < base


def test_navigation_task_sequences(monkeypatch, tmp_path):
    from esnsweep.studies.navigation import task as tasks

    monkeypatch.setenv("ESNSWEEP_CACHE_DIR", str(tmp_path))
    small = {1: demonstrations.demonstration(1, 40), 2: demonstrations.demonstration(2, 60)}
    monkeypatch.setattr(tasks, "navigation_logs", lambda: small)
    data = tasks.build({"name": "navigation", "inputs": "img", "train_log": 1,
                        "presentations": 4}, {}, 0)
    assert data.phases == (0, 160, 60) and data.inputs.shape == (221, 144)
    np.testing.assert_array_equal(data.inputs[1:41], data.inputs[41:81])
    np.testing.assert_array_equal(data.teacher[161:], small[2]["command"])
    assert data.reset_before_test and data.output_activation == "tanh"


def test_logs_are_the_same_from_any_entry_point():
    import subprocess
    import sys

    code = ("from esnsweep.studies.navigation import demonstrations as d; "
            "print(d.checksum(d.demonstration(1, 50)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.stdout.strip() == demonstrations.checksum(demonstrations.demonstration(1, 50))


def test_teacher_controller_reaches_the_ball_in_closed_loop():
    from esnsweep.studies.navigation import online, verdicts

    ctrl = online.teacher_controller(2)
    outcome, seconds = online.find_and_reach(ctrl, online.try_keys(0, [0, 1]), tries=2)
    assert outcome.shape == (2, 2) and (outcome == 1).mean() >= 0.75
    assert (seconds <= online.TRY_STEPS * arena.DT).all()
    text = verdicts.summary(online.tries_table("teacher", outcome, seconds, {}))
    assert "| teacher |" in text


def test_esn_controller_runs_batched():
    from esnsweep.studies.navigation import online

    ctrl = online.esn_controller("esn", [ControllerNet(0), ControllerNet(1)])
    outcome, seconds = online.find_and_reach(ctrl, online.try_keys(0, [0, 1]), tries=1)
    assert outcome.shape == seconds.shape == (2, 1) and set(outcome.ravel()) <= {1, 0, -1, -2}


@pytest.mark.long(35)
def test_navigation_online_is_a_sweep_with_rows_report_and_resume(tmp_path, monkeypatch):
    """``sweep=navigation/online`` is a sweep like the others: one row per trained network
    with its closed-loop tries, honoured overrides, the same tries whatever the chunks, a
    report beside the other learners, and a finished run is not redone."""
    import esnsweep
    from esnsweep.cli import main as cli
    from esnsweep.runtime import store
    from esnsweep.studies.navigation import online
    from esnsweep.studies.navigation import task as tasks

    small = {1: demonstrations.demonstration(1, 40), 2: demonstrations.demonstration(2, 60)}
    monkeypatch.setattr(tasks, "navigation_logs", lambda: small)
    monkeypatch.setattr(online, "TRY_STEPS", 40)
    monkeypatch.setattr(online, "REACH_STEPS", 40)
    args = ["sweep=navigation/online", "grid.replicates=3", "grid.n_units=[20]", "task.tries=2",
            "task.repeats=1", "workers=1", "progress=false"]
    assert cli.main([*args, f"output_dir={tmp_path}/a", f"report_dir={tmp_path}/rep"]) == 0
    df = esnsweep.load_results(tmp_path / "a")
    assert len(df) == 3 and set(df["scheme"]) == {"esn"} and (df["n_units"] == 20).all()
    assert all(len(v) == 2 for v in df["find_outcomes"])
    assert all(len(v) == 1 for v in df["reach_left_seconds"])
    assert (df["find_successes"] == [sum(o == 1 for o in v) for v in df["find_outcomes"]]).all()
    html = (tmp_path / "rep" / "index.html").read_text()
    assert "On-line validation (Fig. 5" in html and "E-C6" in html
    assert "teacher" in html and "perceptron" in html and "mpl-approx" in html
    assert store.read_index(tmp_path / "a")["complete"]
    # One network per part, each alone in the production batch of 8 (filled with copies of
    # itself) instead of three together: the same tries.
    assert online.CONTROLLER_BATCH == 8
    assert cli.main([*args, "chunk_size=1", "report=false", f"output_dir={tmp_path}/b"]) == 0
    b = esnsweep.load_results(tmp_path / "b")
    for col in ("find_outcomes", "find_seconds", "reach_rear_outcomes", "reach_rear_seconds"):
        assert list(map(list, b[col])) == list(map(list, df[col]))


def test_replay_of_a_navigation_network_matches_its_row(tmp_path, monkeypatch):
    """The shared reservoir step: a rebuilt network replayed in NumPy (tanh outputs, state
    reset before the test, state noise while training) scores what the engine recorded."""
    import esnsweep
    from esnsweep.runtime import config, sweep
    from esnsweep.studies.navigation import task as tasks

    small = {1: demonstrations.demonstration(1, 40), 2: demonstrations.demonstration(2, 60)}
    monkeypatch.setattr(tasks, "navigation_logs", lambda: small)
    cfg = config.validate(config.compose([
        "sweep=navigation/offline", "grid.replicates=3", "grid.n_units=[20]", "workers=1",
        "progress=false", "report=false", f"output_dir={tmp_path}/r"]))
    sweep.run(cfg, log=lambda *_: None)
    rows = esnsweep.load_results(cfg.output_dir)
    assert len(rows) == 3 and (rows["status"] == "ok").all()
    for _, row in rows.iterrows():
        net = esnsweep.rebuild(row)
        assert net.noise is not None and net.reset_before_test
        start = net.washout + net.sampling + 1
        d = net.teacher[start : start + net.test]
        mse = np.mean((esnsweep.free_run(net) - d) ** 2)
        np.testing.assert_allclose(mse, row["test_mse"], rtol=1e-9)
