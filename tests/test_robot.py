"""The real robot's imperfections in the on-line loop of the navigation study (issue 13:
esnsweep.studies.navigation.robot, task.robot): config refusals, the clean preset equal to the
stand-in before them bit for bit, each imperfection doing something, the teacher still
reaching the ball."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from esnsweep.runtime import config
from esnsweep.studies.navigation import arena, online
from esnsweep.studies.navigation import robot as robots
from conftest import ControllerNet


def _task(*overrides, tmp_path="/tmp/esnsweep-test-robot"):
    cfg = config.validate(config.compose(["sweep=navigation/online", *overrides,
                                          f"output_dir={tmp_path}/r"]))
    return cfg.raw["task"]


def _khepera() -> robots.Robot:
    return robots.from_task(_task())


@pytest.mark.parametrize("overrides,fragment", [
    (["task.robot.preset=dirty"], "task.robot.preset='dirty' is not one of khepera, clean"),
    (["task.robot.frame_drop=1.0"],
     "task.robot.frame_drop=1.0 is not allowed; allowed: a probability in [0, 1)"),
    (["task.robot.camera_noise=-0.1"], "task.robot.camera_noise=-0.1 is not allowed; allowed"),
    (["task.robot.wheel_slip=1.5"], "task.robot.wheel_slip=1.5 is not allowed; allowed"),
    (["task.robot.ball_bearing=200"], "task.robot.ball_bearing=200.0 is not allowed; allowed"),
    (["task.robot.frame_delay=-1"], "task.robot.frame_delay=-1 must be an integer >= 0"),
    (["task.robot.frame_delay=51"], "task.robot.frame_delay=51 is not allowed; allowed: 0 to 50"),
    (["task.robot.ball_distance=[0.2,0.1]"],
     "task.robot.ball_distance=[0.2, 0.1] is not allowed; allowed: [low, high] m"),
    (["task.robot.ball_distance=[0.05,0.1]"],
     "task.robot.ball_distance value 0.05 is out of range; allowed: [low, high] m"),
    (["task.robot.ball_distance=[0.15]"], "task.robot.ball_distance=[0.15] is not allowed"),
    (["task.robot.preset=clean", "task.robot.frame_drop=0.2"],
     "task.robot.frame_drop=0.2 is set but task.robot.preset=clean replaces every key"),
])
def test_bad_robot_values_have_one_line_messages(overrides, fragment, tmp_path):
    with pytest.raises(config.ConfigError) as e:
        _task(*overrides, tmp_path=tmp_path)
    assert fragment in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("override", ["task.robot.frame_dorp=0.1", "+task.robot.frame_dorp=0.1"])
def test_unknown_robot_key_is_refused(override, tmp_path):
    with pytest.raises(config.ConfigError) as e:
        _task(override, tmp_path=tmp_path)
    msg = str(e.value)
    assert msg.startswith("task.robot.frame_dorp is not a key") and "\n" not in msg
    assert "frame_drop, frame_delay" in msg


def test_presets_and_results_written_before_the_node(tmp_path):
    khepera = _khepera()
    assert robots.from_task(_task("task.robot.preset=clean", tmp_path=tmp_path)) == robots.CLEAN
    assert robots.from_task({"name": "navigation"}) == robots.CLEAN  # rows before task.robot
    assert khepera != robots.CLEAN and khepera.frame_delay >= 1 and khepera.frame_drop > 0
    one = robots.from_task(_task("task.robot.frame_drop=0.25", tmp_path=tmp_path))
    assert one == khepera._replace(frame_drop=0.25)
    # The off-line study composes the node too (its logs never read it).
    assert _task("sweep=navigation/offline", tmp_path=tmp_path)["robot"]["preset"] == "khepera"


def test_baselines_cache_is_keyed_by_the_robot(tmp_path):
    from esnsweep.studies.navigation import report

    khepera, clean = _task(), _task("task.robot.preset=clean", tmp_path=tmp_path)
    slip = _task("task.robot.wheel_slip=0.3", tmp_path=tmp_path)
    names = {report.baselines_file(11, t, 0) for t in (khepera, clean, slip)}
    assert len(names) == 3
    assert report.baselines_file(11, khepera, 0) == report.baselines_file(11, _task(), 0)


def test_clean_preset_reproduces_the_stand_in_bit_for_bit(monkeypatch):
    """Recorded with the code before task.robot existed (commit 4f1b8fb): the pose after one
    teacher try as float hex, exp. 1's outcomes and steps of two ESNs and the teacher, and
    exp. 2 of the teacher with an 80-step timeout."""
    ctrl = online.teacher_controller(1)
    params = jax.tree_util.tree_map(lambda x: x[0], ctrl.params)
    cstate = jax.tree_util.tree_map(lambda x: x[0], ctrl.init)
    world = arena.State(jnp.array([0.5, 0.6, 0.3]), jnp.array([0.55, 0.8]), jnp.zeros(2))
    episode = jax.jit(lambda k, w: online._episode(ctrl.step, params, cstate, w, k, 60,
                                                    robot=robots.CLEAN))
    _, end, _, outcome, steps = episode(jax.random.PRNGKey(3), world)
    assert [float(v).hex() for v in np.asarray(end.robot)] == [
        "0x1.147d8e91d7082p-1", "0x1.71eb637ae8c47p-1", "0x1.752b5fbf64f79p+0"]
    assert (int(outcome), int(steps)) == (1, 47)
    o, s = online.find_and_reach(online.esn_controller("esn", [ControllerNet(0), ControllerNet(1)]),
                                 online.try_keys(0, [0, 1]), 2, robots.CLEAN)
    assert o.tolist() == [[0, 0], [0, 0]] and np.round(s / arena.DT).tolist() == [[300] * 2] * 2
    o, s = online.find_and_reach(ctrl, online.try_keys(4, [0]), 3, robots.CLEAN)
    assert o.tolist() == [[1, 1, 1]] and np.round(s / arena.DT).tolist() == [[52, 49, 64]]
    monkeypatch.setattr(online, "REACH_STEPS", 80)
    r = online.time_to_reach(ctrl, online.try_keys(4, [0]), 1, robots.CLEAN)
    assert {p: (o.tolist(), np.round(t / arena.DT).tolist()) for p, (o, t) in r.items()} == {
        "rear": ([[0]], [[80]]), "left": ([[1]], [[66]]), "right": ([[0]], [[80]])}


def _frames(robot, steps=40):
    """The frames a controller is given for captures 0, 1, 2, ... (scalars)."""
    frames = robots.frames_init({"v": jnp.float64(-1.0)}, robot)
    given = []
    for t in range(steps):
        frames, frame = robots.deliver(jax.random.PRNGKey(t), frames, {"v": jnp.float64(t)},
                                       robot)
        given.append(float(frame["v"]))
    return np.array(given)


def test_frame_delay_and_drop():
    clean = robots.CLEAN
    assert (_frames(clean) == np.arange(40)).all()
    delayed = _frames(clean._replace(frame_delay=3))
    assert (delayed[:3] == -1).all() and (delayed[3:] == np.arange(37)).all()
    dropped = _frames(clean._replace(frame_drop=0.3), steps=200)
    repeats = np.flatnonzero(np.diff(dropped) == 0)
    assert 20 <= len(repeats) <= 100  # about 30 % of the steps see the previous frame again
    # Each step: the new capture, or the frame given the step before.
    assert all(d == t or d == dropped[t - 1] for t, d in enumerate(dropped) if t)


def test_light_colour_and_camera_noise_change_the_image():
    world = arena.State(jnp.array([0.6, 0.6, 0.0]), jnp.array([0.8, 0.6]), jnp.zeros(2))
    key = jax.random.PRNGKey(0)
    clean = robots.CLEAN
    assert robots.conditions(key, clean) == robots.Conditions(None, None)
    cond = robots.conditions(key, clean._replace(light_variation=0.3, colour_cast=0.15))
    scene = np.asarray(cond.scene)
    assert scene.shape == (3,) and (np.abs(scene - 1) <= 0.3 + 0.15 + 0.05).all()
    assert len(set(np.round(scene, 6))) == 3  # a cast: the channels differ
    plain = robots.observe(key, world, clean, robots.Conditions(None, None))
    lit = robots.observe(key, world, clean, cond)
    assert not np.allclose(plain["hsv"], lit["hsv"])
    quiet = clean._replace(camera_noise=0.0, camera_gain=0.0)
    a = robots.observe(jax.random.PRNGKey(1), world, quiet, robots.Conditions(None, None))
    b = robots.observe(jax.random.PRNGKey(2), world, quiet, robots.Conditions(None, None))
    assert np.array_equal(a["hsv"], b["hsv"]) and not np.array_equal(plain["hsv"], a["hsv"])
    # The teacher's bearing: exact in the stand-in, noisy with target_noise.
    noisy = robots.observe(key, world, clean._replace(target_noise=0.1), cond)
    assert noisy["seen"][0] != plain["seen"][0] and noisy["seen"][1] == plain["seen"][1]


def test_wheel_slip_and_motor_noise():
    clean = robots.CLEAN
    wheels = np.stack([np.asarray(robots.conditions(jax.random.PRNGKey(i),
                                                    clean._replace(wheel_slip=0.2)).wheels)
                       for i in range(20)])
    slipping = wheels < 1
    assert (slipping.sum(1) == 1).all() and 0 < slipping[:, 0].sum() < 20
    assert (wheels >= 0.8).all()
    start = arena.State(jnp.array([0.6, 0.6, 0.0]), jnp.zeros(2), jnp.zeros(2))
    key, cmd = jax.random.PRNGKey(0), jnp.array([0.5, 0.5])
    free = arena.drive(key, start, cmd, noise=0.0, offset=0.0)
    slip = arena.drive(key, start, cmd, noise=0.0, offset=0.0, wheels=jnp.array([1.0, 0.8]))
    assert float(free.robot[2]) == 0.0 and float(slip.robot[2]) < 0  # veers to the slow side
    assert float(slip.robot[0]) < float(free.robot[0])
    again = arena.drive(jax.random.PRNGKey(1), start, cmd, noise=0.0, offset=0.0)
    assert np.array_equal(again.robot, free.robot)
    noisy = arena.drive(key, start, cmd)
    assert float(noisy.robot[0]) != float(free.robot[0])


def test_ball_placement_follows_its_keys():
    start = arena.State(jnp.array([0.6, 0.6, 0.5]), jnp.zeros(2), jnp.zeros(2))
    robot = robots.CLEAN._replace(ball_bearing=-45.0, ball_spread=5.0, ball_distance=(0.3, 0.35))
    for i in range(20):
        world = robots.place_left(jax.random.PRNGKey(i), start, robot)
        d = np.asarray(world.ball - world.robot[:2])
        assert 0.3 <= np.hypot(*d) <= 0.35
        bearing = np.degrees(np.arctan2(d[1], d[0]) - 0.5)
        assert -50 <= bearing <= -40


def test_teacher_still_reaches_the_ball_on_the_khepera():
    """The calibration the defaults were chosen by: the scripted teacher finds and reaches the
    ball in >= 95 % of the tries with the Khepera's imperfections (here a short run)."""
    ctrl = online.teacher_controller(4)
    outcome, seconds = online.find_and_reach(ctrl, online.try_keys(9, range(4)), 5, _khepera())
    assert outcome.size == 20 and (outcome == 1).mean() >= 0.95, outcome


def test_identity_leaves_out_what_the_results_do_not_read():
    from esnsweep.runtime import config

    def identity(*overrides):
        return config.validate(config.compose(["sweep=navigation/offline", *overrides])).identity()

    # Off-line, the robot is never read: its keys do not change the results folder's identity.
    assert identity() == identity("task.robot.preset=clean")
    online = ["task.evaluation=online"]
    assert identity(*online) != identity(*online, "task.robot.preset=clean")
    assert identity(*online) != identity(*online, "task.robot.frame_delay=1")
