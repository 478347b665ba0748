"""On-line validation of the navigation study (SCIENCE.md §C8): controllers in closed loop.

    python -m esnsweep.studies.navigation.online [OUT_DIR] [--controllers 11] [--tries 11] [--repeats 3]

Every controller drives the simulated robot from its own camera frames (8 x 6 HSV, setup
IMG), batched with ``vmap`` over controllers and ``lax.scan`` over time:

- Exp. 1 (find and reach): ``tries`` consecutive tries per controller from the pose the last
  one ended in (the first from the arena centre, random heading); the ball is put at +90 +- 10
  deg, 0.15-0.20 m centre to centre. Success = gap <= 2 cm within 30 s; failure = timeout,
  the robot standing still (both wheels below 5 mm/s) for 3 s, or wall contact for 2 s.
  ESN state is not reset between tries. Reported: success rate with a Wilson 95 % interval.
- Exp. 2 (time to reach): the ball 0.23 m from the robot at the rear, left or right,
  ``repeats`` fresh starts per controller (x = 0, 20 still warm-up steps), 120 s timeout.
  Reported per position: fraction reached, median time, [min, max] of per-controller means.

Controllers: the scripted teacher (calibration), the navigation ESN and the ESN without
recurrences (trained by the engine on log 2 x 4), the perceptron and MPL-approx (trained
on log 2). Results go to ``online.parquet`` (one row per try) and ``online.md``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from esnsweep.studies.navigation import arena, demonstrations
from esnsweep.report.expectations import wilson

TRY_STEPS = 300  # 30 s
REACH_STEPS = 1200  # 120 s
WARMUP = 20
STILL_STEPS = 30
WALL_STEPS = 20
POSITIONS = {"rear": np.pi, "left": np.pi / 2, "right": -np.pi / 2}
PAPER_SUCCESS = {"esn": 0.73, "esn-norec": 0.70, "mpl-approx": 0.67}


class Controller(NamedTuple):
    """A batch of controllers of one kind: ``step(params, state, obs) -> (state, command)``."""

    name: str
    params: object  # pytree with a leading controller axis
    init: object  # pytree with a leading controller axis
    step: object


def esn_controller(name, nets) -> Controller:
    """Trained ESNs in closed loop with the robot: the camera as input, their own last
    command fed back through W_fb, tanh outputs (the reservoir step of the engine)."""
    from esnsweep.core.esn import readout, reservoir_step

    stack = [jnp.asarray(np.stack([getattr(n, k) for n in nets]))
             for k in ("W", "W_in", "W_fb", "W_out")]
    init = (jnp.zeros((len(nets), nets[0].W.shape[0])), jnp.zeros((len(nets), 2)))

    def step(p, state, obs):
        w, w_in, w_fb, w_out = p
        x, y = state
        x = reservoir_step(x, obs["hsv"], y, w, w_in, w_fb)
        y = readout(w_out, x, "tanh")
        return (x, y), y

    return Controller(name, tuple(stack), init, step)


def perceptron_controller(params_list) -> Controller:
    from esnsweep.studies.navigation.offline import perceptron_forward

    params = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *params_list)

    def step(p, s, obs):
        return s, perceptron_forward(p, obs["hsv"])

    return Controller("perceptron", params, jnp.zeros(len(params_list)), step)


def mpl_controller(rules_list, sigma=0.1) -> Controller:
    params = jax.tree_util.tree_map(lambda *a: jnp.stack([jnp.asarray(x) for x in a]), *rules_list)

    def step(p, s, obs):
        feat, proto, w, d = p
        z = obs["hsv"][feat]
        act = jnp.exp(-jnp.mean((z - proto) ** 2, -1) / (2 * sigma**2)) * w
        tot = act.sum()
        y = act @ d / (tot + 1e-12)
        return s, jnp.where(tot < 1e-9, d.mean(0), y)

    return Controller("mpl-approx", params, jnp.zeros(len(rules_list)), step)


def teacher_controller(count: int) -> Controller:
    """The scripted teacher as a controller (its 2-step latency included; no glitches)."""
    init = jnp.zeros((count, demonstrations.LATENCY, 3))

    def step(p, seen, obs):
        cmd = demonstrations.teacher_command(seen, jnp.int32(-1), jnp.int32(0), jnp.zeros(2))
        seen = jnp.concatenate([seen[1:], obs["seen"][None]], 0)
        return seen, cmd

    return Controller("teacher", jnp.zeros(count), init, step)


def _observe(key, world):
    _, _, vec = arena.camera(key, world)
    return {"hsv": vec, "seen": demonstrations.observe(world)}


def _episode(ctrl: Controller, params, cstate, world, key, steps, still_ok=False):
    """Run one try until success/failure; returns (cstate, world, outcome, steps taken).

    outcome: 1 reached, 0 timeout, -1 stood still, -2 wall contact."""

    def body(carry, k):
        cstate, world, done, outcome, t, still, wall = carry
        k1, k2 = jax.random.split(k)
        obs = _observe(k1, world)
        new_c, cmd = ctrl.step(params, cstate, obs)
        cmd = jnp.clip(cmd, -1.0, 1.0)
        new_w = arena.drive(k2, world, cmd)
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
        outcome = jnp.where(done, outcome, new_outcome)
        t = jnp.where(done, t, t + 1)
        return (cstate, world, done | end, outcome, t, still, wall), None

    init = (cstate, world, jnp.bool_(False), jnp.int32(0), jnp.int32(0), jnp.int32(0), jnp.int32(0))
    (cstate, world, _, outcome, t, _, _), _ = jax.lax.scan(body, init, jax.random.split(key, steps))
    return cstate, world, outcome, t


def _place_left(key, world):
    k1, k2 = jax.random.split(key)
    a = world.robot[2] + np.pi / 2 + jax.random.uniform(k1, minval=-1, maxval=1) * np.radians(10)
    dist = jax.random.uniform(k2, minval=0.15, maxval=0.20)
    ball = world.robot[:2] + dist * jnp.array([jnp.cos(a), jnp.sin(a)])
    bad = jnp.any(ball < 0.08) | jnp.any(ball > arena.SIZE - 0.08)
    robot = jnp.where(bad, jnp.array([arena.SIZE / 2, arena.SIZE / 2, world.robot[2]]), world.robot)
    a = robot[2] + np.pi / 2
    ball = jnp.where(bad, robot[:2] + dist * jnp.array([jnp.cos(a), jnp.sin(a)]), ball)
    return arena.State(robot, ball, jnp.zeros(2))


def find_and_reach(ctrl: Controller, key, tries: int) -> pd.DataFrame:
    """Exp. 1 for every controller of ``ctrl``: one row per (controller, try)."""

    def one(params, cstate, k):
        k0, k = jax.random.split(k)
        world = arena.State(jnp.array([arena.SIZE / 2, arena.SIZE / 2,
                                       jax.random.uniform(k0, minval=-np.pi, maxval=np.pi)]),
                            jnp.zeros(2), jnp.zeros(2))

        def attempt(carry, kk):
            cstate, world = carry
            ka, kb = jax.random.split(kk)
            world = _place_left(ka, world)
            cstate, world, outcome, t = _episode(ctrl, params, cstate, world, kb, TRY_STEPS)
            return (cstate, world), (outcome, t)

        _, (outcome, t) = jax.lax.scan(attempt, (cstate, world), jax.random.split(k, tries))
        return outcome, t

    n = jax.tree_util.tree_leaves(ctrl.init)[0].shape[0]
    outcome, t = jax.jit(jax.vmap(one))(ctrl.params, ctrl.init, jax.random.split(key, n))
    outcome, t = np.asarray(outcome), np.asarray(t)
    return pd.DataFrame([{"method": ctrl.name, "experiment": "find_and_reach", "controller": c,
                          "try": k, "outcome": int(outcome[c, k]), "seconds": t[c, k] * arena.DT}
                         for c in range(n) for k in range(tries)])


def time_to_reach(ctrl: Controller, key, repeats: int) -> pd.DataFrame:
    """Exp. 2: rows per (controller, position, repeat)."""

    def one(params, cstate, k, angle):
        k0, k1, k2 = jax.random.split(k, 3)
        heading = jax.random.uniform(k0, minval=-np.pi, maxval=np.pi)
        robot = jnp.array([arena.SIZE / 2, arena.SIZE / 2, heading])
        a = heading + angle
        ball = robot[:2] + 0.23 * jnp.array([jnp.cos(a), jnp.sin(a)])
        world = arena.State(robot, ball, jnp.zeros(2))
        cstate = jax.tree_util.tree_map(jnp.zeros_like, cstate)

        def still(cs, kk):  # warm-up with the robot held still
            cs, _ = ctrl.step(params, cs, _observe(kk, world))
            return cs, None

        cstate, _ = jax.lax.scan(still, cstate, jax.random.split(k1, WARMUP))
        _, _, outcome, t = _episode(ctrl, params, cstate, world, k2, REACH_STEPS, still_ok=True)
        return outcome, t

    n = jax.tree_util.tree_leaves(ctrl.init)[0].shape[0]
    run = jax.jit(jax.vmap(one, in_axes=(0, 0, 0, None)))
    rows = []
    for p, (pos, angle) in enumerate(POSITIONS.items()):
        for r in range(repeats):
            keys = jax.random.split(jax.random.fold_in(key, 10 * p + r), n)
            outcome, t = (np.asarray(a) for a in run(ctrl.params, ctrl.init, keys, angle))
            rows += [{"method": ctrl.name, "experiment": "time_to_reach", "controller": c,
                      "position": pos, "repeat": r, "outcome": int(outcome[c]),
                      "seconds": t[c] * arena.DT} for c in range(n)]
    return pd.DataFrame(rows)


def controllers(count: int, workdir: Path) -> list[Controller]:
    """Every method's ``count`` controllers, trained on log 2 (IMG setup)."""
    from esnsweep.studies.navigation import offline as navigation
    from esnsweep.run import rebuilding

    out = [teacher_controller(count)]
    for recurrent, name in ((True, "esn"), (False, "esn-norec")):
        df = navigation.esn_runs("img", 2, recurrent, workdir)
        nets = [rebuilding.rebuild(r) for _, r in df.head(count).iterrows()]
        out.append(esn_controller(name, nets))
    train, test = navigation._data("img", 2)
    out.append(perceptron_controller([
        navigation.perceptron(jax.random.PRNGKey(2000 + i), train, test, return_params=True)[2]
        for i in range(count)]))
    out.append(mpl_controller([
        navigation.mpl_approx(np.random.default_rng([2, i]), train, test, return_rules=True)[2]
        for i in range(count)]))
    return out


def summary(results: pd.DataFrame) -> str:
    lines = ["| method | exp. 1 success | 95 % CI | paper | rear | left | right |",
             "|---|---|---|---|---|---|---|"]
    for method, g in results.groupby("method", sort=False):
        e1 = g[g["experiment"] == "find_and_reach"]
        k, n = int((e1["outcome"] == 1).sum()), len(e1)
        lo, hi = wilson(k, n) if n else (float("nan"), float("nan"))
        cells = []
        e2 = g[g["experiment"] == "time_to_reach"]
        for pos in POSITIONS:
            if len(e2) == 0:
                cells.append("not run")
                continue
            p = e2[(e2["position"] == pos)]
            ok = p[p["outcome"] == 1]
            if len(ok) == 0:
                cells.append("never reach")
                continue
            per = ok.groupby("controller")["seconds"].mean()
            cells.append(f"{len(ok) / len(p):.0%} reached, median {ok['seconds'].median():.0f}s, "
                         f"{per.min():.0f}s to {per.max():.0f}s")
        paper = PAPER_SUCCESS.get(method)
        lines.append(f"| {method} | {k}/{max(n, 1)} = {k / max(n, 1):.0%} | [{lo:.2f}, {hi:.2f}] | "
                     f"{'' if paper is None else f'{paper:.0%}'} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def expectations(results: pd.DataFrame) -> list[tuple[str, str, str, bool]]:
    """SCIENCE.md §C9 E-C6 / E-C7 on the on-line results: (id, text, measured, held)."""
    e1 = results[results["experiment"] == "find_and_reach"]
    rate = e1.groupby("method")["outcome"].apply(lambda o: float((o == 1).mean()))
    out = []
    if {"esn", "esn-norec", "mpl-approx", "perceptron"} <= set(rate.index):
        held = rate["esn"] >= rate["esn-norec"] >= rate["mpl-approx"] > rate["perceptron"] + 0.2
        out.append(("E-C6", "success ESN >= ESN-norec >= MPL-approx >> perceptron",
                    ", ".join(f"{k} {v:.0%}" for k, v in rate.items()), bool(held)))
    e2 = results[(results["experiment"] == "time_to_reach") & (results["outcome"] == 1)]
    if len(e2):
        med = e2.groupby(["method", "position"])["seconds"].median().unstack()
        left_fastest = bool((med.idxmin(axis=1) == "left").all())
        out.append(("E-C7a", "left is the fastest position for every method",
                    "; ".join(f"{k}: " + ", ".join(f"{p} {v:.0f}s" for p, v in r.dropna().items())
                              for k, r in med.iterrows()), left_fastest))
        reached = results[results["experiment"] == "time_to_reach"].groupby(
            ["method", "position"])["outcome"].apply(lambda o: float((o == 1).mean())).unstack()
        if "mpl-approx" in reached.index:
            r = reached.loc["mpl-approx"]
            out.append(("E-C7b", "MPL-approx fails or is slow on the rear/right positions",
                        ", ".join(f"{p} {v:.0%} reached" for p, v in r.items()),
                        bool(min(r.get("rear", 1), r.get("right", 1)) < 0.5)))
    return out


def run_study(out: Path, n_controllers: int, tries: int, repeats: int) -> pd.DataFrame:
    """Both experiments for every learner; ``online.parquet`` and ``online.md`` in ``out``."""
    from esnsweep.run import store
    from esnsweep.studies.navigation.offline import expectation_lines

    out.mkdir(parents=True, exist_ok=True)
    frames = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, ctrl in enumerate(controllers(n_controllers, Path(tmp))):
            key = jax.random.PRNGKey(7 + i)
            frames.append(find_and_reach(ctrl, key, tries))
            frames.append(time_to_reach(ctrl, jax.random.fold_in(key, 1), repeats))
    results = pd.concat(frames, ignore_index=True)
    buf = results.to_parquet()
    store.atomic_write_bytes(out / "online.parquet", buf)
    text = summary(results) + "\n" + expectation_lines(expectations(results))
    store.atomic_write_bytes(out / "online.md", text.encode())
    return results


def render(out: Path, results: pd.DataFrame, title: str) -> Path:
    """The HTML report of the on-line study (tables and §C9 expectations)."""
    from esnsweep.studies.navigation.offline import expectation_lines
    from esnsweep.report.tables import page

    intro = ("On-line validation (SCIENCE.md §C8): find-and-reach success (exp. 1) and time to "
             "reach from three start positions (exp. 2; x-y s = range of per-controller mean "
             "times). The teacher row calibrates the simulator.")
    return page(out, title, intro, summary(results), expectation_lines(expectations(results)))


def execute(cfg, with_report: bool) -> dict:
    """``sweep=navigation/online``: the closed-loop study (not a grid of networks)."""
    from esnsweep.run import store

    out = cfg.output_dir
    if out.exists() and any(p for p in out.iterdir() if p.name != ".hydra") and not cfg.overwrite:
        raise store.StoreError(f"output_dir={str(out)!r} is not empty; use another output_dir "
                               f"or overwrite=true")
    t = cfg.task
    results = run_study(out, t["controllers"], t["tries"], t["repeats"])
    print((out / "online.md").read_text(), end="")
    print(f"esnsweep: {len(results):,} tries -> {out / 'online.parquet'}")
    summary = {"computed": len(results), "folder": str(out)}
    if with_report:
        report = render(cfg.report_dir, results, cfg.sweep_name)
        print(f"esnsweep: report -> {report}")
        summary["report"] = str(report)
    return summary



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="results/navigation/online")
    ap.add_argument("--controllers", type=int, default=11)
    ap.add_argument("--tries", type=int, default=11)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    out = Path(args.out)
    run_study(out, args.controllers, args.tries, args.repeats)
    print((out / "online.md").read_text(), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
