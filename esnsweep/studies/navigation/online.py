"""On-line validation of the navigation study (docs/science/navigation.md §C8): controllers in
closed loop.

``esnsweep sweep=navigation/online`` (``-m esn.recurrent=true,false`` for the ESN without
recurrences beside it) is a sweep like any other: the engine trains the networks (one row
each, ``grid.replicates`` controllers per cell) and every trained network then drives the
simulated robot (:func:`closed_loop_columns`, the study's derived columns). Every controller
drives the simulated robot from its own camera frames (8 x 6 HSV, setup IMG), batched with
``vmap`` over controllers and ``lax.scan`` over time:

- Exp. 1 (find and reach): ``tries`` consecutive tries per controller from the pose the last
  one ended in (the first from the arena centre, random heading); the ball is put at +90 +- 10
  deg, 0.15-0.20 m centre to centre (``task.robot.ball_*``). Success = gap <= 2 cm within
  30 s; failure = timeout, the robot standing still (both wheels below 5 mm/s) for 3 s, or
  wall contact for 2 s.
  ESN state is not reset between tries. Reported: success rate with a Wilson 95 % interval.
- Exp. 2 (time to reach): the ball 0.23 m from the robot at the rear, left or right,
  ``repeats`` fresh starts per controller (x = 0, 20 still warm-up steps), 120 s timeout.
  Reported per position: fraction reached, median time, [min, max] of per-controller means.

The loop runs with the imperfections of a real Khepera II with its camera (``task.robot``,
:mod:`.robot`: camera noise, light and colour per try, dropped and delayed frames, motor
noise, wheel slip, the ball's placement); ``task.robot.preset=clean`` is the stand-in without
them. The report compares them with the other learners in the same loop
(:mod:`.baselines`: the scripted teacher as calibration, the perceptron and MPL-approx,
trained on log 2, computed once per robot and cached beside the results) and judges them
(:mod:`.verdicts`). Controllers run in fixed batches of
``CONTROLLER_BATCH`` with keys from the sweep's seed and the network's id, so a network's
tries are the same whatever ran beside it.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from esnsweep.studies.navigation import arena, demonstrations
from esnsweep.studies.navigation import robot as robots
from esnsweep.studies.navigation.robot import CLEAN, Robot

TRY_STEPS = 300  # 30 s
REACH_STEPS = 1200  # 120 s
WARMUP = 20
STILL_STEPS = 30
WALL_STEPS = 20
POSITIONS = {"rear": np.pi, "left": np.pi / 2, "right": -np.pi / 2}


class Controller(NamedTuple):
    """A batch of controllers of one kind: ``step(params, state, obs) -> (state, command)``.

    ``step`` is a module-level function (one object per kind), so the compiled closed-loop
    programs, which take it as a static argument, are traced once per kind and shape in a
    process, not once per batch of controllers."""

    name: str
    params: object  # pytree with a leading controller axis
    init: object  # pytree with a leading controller axis
    step: object


def _esn_step(p, state, obs):
    from esnsweep.core.esn import readout, reservoir_step

    w, w_in, w_fb, w_out, w_bias, a = p
    x, y = state
    h = reservoir_step(x, obs["hsv"], y, w, w_in, w_fb, w_bias=w_bias)
    x = (1.0 - a) * x + a * h
    y = readout(w_out, x, "tanh")
    return (x, y), y


def esn_controller(name, nets) -> Controller:
    """Trained ESNs in closed loop with the robot: the camera as input, their own last
    command fed back through W_fb, tanh outputs (the reservoir step of the engine)."""
    stack = [jnp.asarray(np.stack([getattr(n, k) for n in nets]))
             for k in ("W", "W_in", "W_fb", "W_out", "W_bias", "leak_rate")]
    init = (jnp.zeros((len(nets), nets[0].W.shape[0])), jnp.zeros((len(nets), 2)))
    return Controller(name, tuple(stack), init, _esn_step)


def _perceptron_step(p, s, obs):
    from esnsweep.studies.navigation.offline import perceptron_forward

    return s, perceptron_forward(p, obs["hsv"])


def perceptron_controller(params_list) -> Controller:
    params = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *params_list)
    return Controller("perceptron", params, jnp.zeros(len(params_list)), _perceptron_step)


@functools.lru_cache(maxsize=None)
def _mpl_step(sigma: float):
    def step(p, s, obs):
        feat, proto, w, d = p
        z = obs["hsv"][feat]
        act = jnp.exp(-jnp.mean((z - proto) ** 2, -1) / (2 * sigma**2)) * w
        tot = act.sum()
        y = act @ d / (tot + 1e-12)
        return s, jnp.where(tot < 1e-9, d.mean(0), y)

    return step


def mpl_controller(rules_list, sigma=0.1) -> Controller:
    params = jax.tree_util.tree_map(lambda *a: jnp.stack([jnp.asarray(x) for x in a]), *rules_list)
    return Controller("mpl-approx", params, jnp.zeros(len(rules_list)), _mpl_step(float(sigma)))


def _teacher_step(p, seen, obs):
    cmd = demonstrations.teacher_command(seen, jnp.int32(-1), jnp.int32(0), jnp.zeros(2))
    seen = jnp.concatenate([seen[1:], obs["seen"][None]], 0)
    return seen, cmd


def teacher_controller(count: int) -> Controller:
    """The scripted teacher as a controller (its 2-step latency included; no glitches)."""
    init = jnp.zeros((count, demonstrations.LATENCY, 3))
    return Controller("teacher", jnp.zeros(count), init, _teacher_step)


def _observe(key, world, robot: Robot = CLEAN, cond=robots.Conditions(None, None)):
    """The sensors at one step (:func:`robot.observe`): ``hsv`` and the teacher's ``seen``."""
    return robots.observe(key, world, robot, cond)


def _episode(step, params, cstate, world, key, steps, still_ok=False,
             robot: Robot = CLEAN, frames=None, cond=robots.Conditions(None, None)):
    """Run one try of a controller (``step``, ``params``, state ``cstate``) until
    success/failure; returns (cstate, world, frames, outcome, steps taken). ``robot``: the
    imperfections; ``frames``: the camera's frame pipeline (:func:`robot.frames_init`; None =
    filled with this try's first capture); ``cond``: the try's light and slipping wheel
    (:func:`robot.conditions`).

    outcome: 1 reached, 0 timeout, -1 stood still, -2 wall contact."""
    if frames is None:
        frames = robots.frames_init(_observe(jax.random.fold_in(key, 2), world, robot, cond),
                                    robot)

    def body(carry, k):
        cstate, world, frames, done, outcome, t, still, wall = carry
        k1, k2 = jax.random.split(k)
        # The imperfections draw from a key folded from the step's, so that the camera and
        # the motors draw what they did without them (the clean preset, bit for bit).
        new_f, obs = robots.deliver(jax.random.fold_in(k, 1), frames,
                                    _observe(k1, world, robot, cond), robot)
        new_c, cmd = step(params, cstate, obs)
        cmd = jnp.clip(cmd, -1.0, 1.0)
        new_w = arena.drive(k2, world, cmd, noise=robot.motor_noise, offset=robot.motor_offset,
                            wheels=cond.wheels)
        q = arena.quantise(cmd)
        still = jnp.where(jnp.all(jnp.abs(q) * arena.V_MAX < 0.005), still + 1, 0)
        r = new_w.robot
        at_wall = jnp.any(r[:2] <= arena.ROBOT_RADIUS + 1e-6) | jnp.any(
            r[:2] >= arena.SIZE - arena.ROBOT_RADIUS - 1e-6)
        wall = jnp.where(at_wall, wall + 1, 0)
        reached = arena.gap(new_w) <= arena.REACHED_GAP
        fail_still = (still >= STILL_STEPS) & (not still_ok)
        fail_wall = wall >= WALL_STEPS
        new_outcome = jnp.where(reached, 1, jnp.where(fail_still, -1, jnp.where(fail_wall, -2, 0)))
        end = reached | fail_still | fail_wall
        keep = lambda a, b: jax.tree_util.tree_map(lambda x, y: jnp.where(done, x, y), a, b)  # noqa: E731
        cstate = keep(cstate, new_c)
        world = keep(world, new_w)
        frames = keep(frames, new_f)
        outcome = jnp.where(done, outcome, new_outcome)
        t = jnp.where(done, t, t + 1)
        return (cstate, world, frames, done | end, outcome, t, still, wall), None

    init = (cstate, world, frames, jnp.bool_(False), jnp.int32(0), jnp.int32(0), jnp.int32(0),
            jnp.int32(0))
    (cstate, world, frames, _, outcome, t, _, _), _ = jax.lax.scan(
        body, init, jax.random.split(key, steps))
    return cstate, world, frames, outcome, t


def find_and_reach(ctrl: Controller, keys, tries: int, robot: Robot = CLEAN):
    """Exp. 1 for every controller of ``ctrl`` (``keys``: one PRNG key each) with the
    imperfections ``robot``: outcomes and seconds, each (controllers, tries). The camera's
    frame pipeline runs on from one try to the next (the ball is moved while it does)."""
    outcome, t = _find_and_reach(ctrl.step, ctrl.params, ctrl.init, jnp.asarray(keys), tries,
                                 robot, TRY_STEPS)
    return np.asarray(outcome), np.asarray(t) * arena.DT


@functools.partial(jax.jit, static_argnums=(0, 4, 5, 6))
def _find_and_reach(step, params, init, keys, tries, robot, steps):
    def one(params, cstate, k):
        k0, k = jax.random.split(k)
        world = arena.State(jnp.array([arena.SIZE / 2, arena.SIZE / 2,
                                       jax.random.uniform(k0, minval=-np.pi, maxval=np.pi)]),
                            jnp.zeros(2), jnp.zeros(2))
        frames = robots.frames_init(_observe(jax.random.fold_in(k0, 1), world, robot), robot)

        def attempt(carry, kk):
            cstate, world, frames = carry
            ka, kb = jax.random.split(kk)
            world = robots.place_left(ka, world, robot)
            cond = robots.conditions(jax.random.fold_in(kk, 1), robot)
            cstate, world, frames, outcome, t = _episode(step, params, cstate, world, kb, steps,
                                                         robot=robot, frames=frames, cond=cond)
            return (cstate, world, frames), (outcome, t)

        _, (outcome, t) = jax.lax.scan(attempt, (cstate, world, frames),
                                       jax.random.split(k, tries))
        return outcome, t

    return jax.vmap(one)(params, init, keys)


def time_to_reach(ctrl: Controller, keys, repeats: int, robot: Robot = CLEAN) -> dict:
    """Exp. 2 for every controller (``keys``: one each) with the imperfections ``robot``:
    position -> (outcomes, seconds), each (controllers, repeats); the run ``r`` from position
    number ``p`` draws from ``fold_in(key, 10 p + r)``."""
    keys = jnp.asarray(keys)
    out = {}
    for p, (pos, angle) in enumerate(POSITIONS.items()):
        runs = [_time_to_reach(ctrl.step, ctrl.params, ctrl.init, keys, angle, 10 * p + r,
                               robot, REACH_STEPS) for r in range(repeats)]
        out[pos] = (np.stack([np.asarray(o) for o, _ in runs], 1),
                    np.stack([np.asarray(t) for _, t in runs], 1) * arena.DT)
    return out


@functools.partial(jax.jit, static_argnums=(0, 6, 7))
def _time_to_reach(step, params, init, keys, angle, salt, robot, steps):
    def one(params, cstate, k):
        k = jax.random.fold_in(k, salt)
        k0, k1, k2 = jax.random.split(k, 3)
        heading = jax.random.uniform(k0, minval=-np.pi, maxval=np.pi)
        pose = jnp.array([arena.SIZE / 2, arena.SIZE / 2, heading])
        a = heading + angle
        ball = pose[:2] + 0.23 * jnp.array([jnp.cos(a), jnp.sin(a)])
        world = arena.State(pose, ball, jnp.zeros(2))
        cstate = jax.tree_util.tree_map(jnp.zeros_like, cstate)
        cond = robots.conditions(jax.random.fold_in(k, 1), robot)
        frames = robots.frames_init(_observe(jax.random.fold_in(k, 2), world, robot, cond),
                                    robot)

        def still(carry, kk):  # warm-up with the robot held still (the camera running)
            cs, frames = carry
            frames, obs = robots.deliver(jax.random.fold_in(kk, 1), frames,
                                         _observe(kk, world, robot, cond), robot)
            cs, _ = step(params, cs, obs)
            return (cs, frames), None

        (cstate, frames), _ = jax.lax.scan(still, (cstate, frames), jax.random.split(k1, WARMUP))
        _, _, _, outcome, t = _episode(step, params, cstate, world, k2, steps,
                                       still_ok=True, robot=robot, frames=frames, cond=cond)
        return outcome, t

    return jax.vmap(one)(params, init, keys)


def tries_table(method: str, outcome, seconds, reach: dict) -> pd.DataFrame:
    """One row per (controller, try) of exp. 1 and per (controller, position, repeat) of
    exp. 2: the long table the summary and the expectations read."""
    n, tries = outcome.shape
    rows = [{"method": method, "experiment": "find_and_reach", "controller": c, "try": k,
             "outcome": int(outcome[c, k]), "seconds": float(seconds[c, k])}
            for c in range(n) for k in range(tries)]
    for pos, (o, t) in reach.items():
        rows += [{"method": method, "experiment": "time_to_reach", "controller": c,
                  "position": pos, "repeat": r, "outcome": int(o[c, r]),
                  "seconds": float(t[c, r])} for c in range(n) for r in range(o.shape[1])]
    return pd.DataFrame(rows)


# Controllers per compiled closed-loop program: a fixed size, so a network's tries do not
# depend on how many others run beside it (as the engine's micro-batches).
CONTROLLER_BATCH = 8
# Folded into the sweep's seed for the closed-loop tries (apart from the networks' weights).
TRIES_STREAM = 0xC8


def try_keys(seed: int, streams) -> np.ndarray:
    """One key per controller: fold_in(fold_in(PRNGKey(seed), TRIES_STREAM), stream)."""
    root = jax.random.fold_in(jax.random.PRNGKey(seed), TRIES_STREAM)
    return np.asarray(jax.vmap(lambda s: jax.random.fold_in(root, s))(
        jnp.asarray(np.asarray(streams, dtype=np.uint32))))


def evaluate(make_controller, members: list, keys: np.ndarray, tries: int, repeats: int,
             robot: Robot = CLEAN):
    """Both experiments for ``members`` (networks or trained baselines) in fixed batches of
    ``CONTROLLER_BATCH`` (the last filled with copies of its first), with the imperfections
    ``robot``; returns exp. 1's (outcome, seconds) and exp. 2's {position: (outcome,
    seconds)} for the members."""
    n = len(members)
    outs, secs, reach = [], [], {p: ([], []) for p in POSITIONS}
    for i in range(0, n, CONTROLLER_BATCH):
        part = list(range(i, min(i + CONTROLLER_BATCH, n)))
        fill = part + [part[0]] * (CONTROLLER_BATCH - len(part))
        ctrl = make_controller([members[j] for j in fill])
        k = jnp.asarray(keys[fill])
        o, t = find_and_reach(ctrl, k, tries, robot)
        outs.append(o[: len(part)])
        secs.append(t[: len(part)])
        for pos, (ro, rt) in time_to_reach(ctrl, jax.vmap(lambda x: jax.random.fold_in(x, 1))(k),
                                           repeats, robot).items():
            reach[pos][0].append(ro[: len(part)])
            reach[pos][1].append(rt[: len(part)])
    return (np.concatenate(outs), np.concatenate(secs),
            {p: (np.concatenate(o), np.concatenate(t)) for p, (o, t) in reach.items()})


def closed_loop_columns(rows: pd.DataFrame, task: dict) -> pd.DataFrame:
    """The result rows of trained navigation ESNs with their closed-loop tries: per network
    ``find_outcomes`` / ``find_seconds`` (exp. 1, ``task.tries`` tries; outcome 1 = reached),
    ``find_successes``, and per start position ``reach_<pos>_outcomes`` / ``_seconds``
    (exp. 2, ``task.repeats`` runs each), with the robot's imperfections ``task.robot``
    (:func:`robot.from_task`). A network that diverged off-line is not driven."""
    from esnsweep.runtime.rebuilding import rebuild

    ok = np.flatnonzero((rows["status"] == "ok").to_numpy())
    n, tries, repeats = len(rows), task["tries"], task["repeats"]
    find_o = np.full((n, tries), -9)
    find_s = np.full((n, tries), np.nan)
    reach = {p: (np.full((n, repeats), -9), np.full((n, repeats), np.nan)) for p in POSITIONS}
    if len(ok):
        nets = [rebuild(rows.iloc[i]) for i in ok]
        keys = try_keys(int(rows["seed"].iloc[0]), rows["network_id"].to_numpy()[ok])
        o, t, r = evaluate(lambda m: esn_controller("esn", m), nets, keys, tries, repeats,
                           robots.from_task(task))
        find_o[ok], find_s[ok] = o, t
        for p in POSITIONS:
            reach[p][0][ok], reach[p][1][ok] = r[p]
    rows["find_outcomes"] = [list(map(int, v)) for v in find_o]
    rows["find_seconds"] = [list(map(float, v)) for v in find_s]
    rows["find_successes"] = (find_o == 1).sum(1).astype(np.int64)
    for p, (o, t) in reach.items():
        rows[f"reach_{p}_outcomes"] = [list(map(int, v)) for v in o]
        rows[f"reach_{p}_seconds"] = [list(map(float, v)) for v in t]
    return rows


def rows_table(df: pd.DataFrame) -> pd.DataFrame:
    """The long table (``tries_table``) of a results folder's closed-loop columns, one method
    per label (``esn``, ``esn-norec``); networks never driven are left out."""
    frames = []
    for label, sub in df.groupby("scheme", sort=False):
        sub = sub[sub["find_successes"].notna() & (sub["status"] == "ok")]
        if len(sub) == 0:
            continue
        outcome = np.array(sub["find_outcomes"].tolist())
        seconds = np.array(sub["find_seconds"].tolist())
        reach = {p: (np.array(sub[f"reach_{p}_outcomes"].tolist()),
                     np.array(sub[f"reach_{p}_seconds"].tolist())) for p in POSITIONS}
        frames.append(tries_table(str(label), outcome, seconds, reach))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
