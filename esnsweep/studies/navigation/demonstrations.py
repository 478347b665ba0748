"""The scripted teacher of the navigation study and its demonstration logs
(docs/science/navigation.md §C4).

The teacher (a stand-in for the paper's human with a pad) goes forward slowly turning left
until it sees the ball, then drives at it keeping it centred; it reacts with a 0.2 s
(2-step) latency, stops for 1 s at contact, and with probability 0.01 per step makes a
3-step "involuntary glitch". After a stop the ball is placed anew relative to the robot
(distance U[0.15, 0.30] m; bearing: 50 % left 90 +- 20 deg, 25 % anywhere, 25 % ahead
+- 30 deg); in 25 % of the episodes it rolls at 15 mm/s. A spot closer than 8 cm to a wall
teleports the robot to the centre with a random heading first (flagged in the log).

``python -m esnsweep.studies.navigation.demonstrations [OUT_DIR]`` writes the two logs of the study (475 and
880 steps, teacher seeds 1 and 2) as ``log1.npz``/``log2.npz`` with a SHA-256 of their
arrays, a picture of the arena with the robot's path and the Fig. 6 histogram of where the
target appears in the image.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from esnsweep.studies.navigation import arena

LOG_STEPS = {1: 475, 2: 880}
LATENCY = 2
STOP_STEPS = 10
GLITCH_P = 0.01
GLITCH_STEPS = 3
GLITCHES = np.array([[-0.3, 0.3], [0.3, -0.3], [0.5, 0.5], [0.0, 0.0]])
SEARCH = np.array([0.1, 0.35])


class TeacherState(NamedTuple):
    world: arena.State
    seen: jax.Array  # (LATENCY, 3): delayed (bearing, visible, gap), oldest first
    stop: jax.Array  # steps left standing still after contact (-1 = driving)
    glitch: jax.Array  # steps left in a glitch
    glitch_command: jax.Array  # (2,)


def teacher_command(seen, stop, glitch, glitch_command):
    """The teacher's (m_L, m_R) from its delayed observation."""
    b, visible, g = seen[0]
    e = b / (arena.FOV_H / 2)
    turn = jnp.clip(0.6 * e, -0.3, 0.3)
    fwd = jnp.where(g > 0.06, 0.5, 0.3)
    track = jnp.array([fwd - turn, fwd + turn])
    cmd = jnp.where(visible > 0.5, track, jnp.asarray(SEARCH))
    cmd = jnp.where(stop >= 0, jnp.zeros(2), cmd)
    return jnp.where(glitch > 0, glitch_command, cmd)


def place_ball(key, world: arena.State):
    """A new ball spot relative to the robot, teleporting the robot if it is near a wall."""
    k = jax.random.split(key, 6)
    x, y, th = world.robot
    mix = jax.random.uniform(k[0])
    rel = jnp.where(mix < 0.5, jnp.pi / 2 + jax.random.uniform(k[1], minval=-1, maxval=1) * np.radians(20),
                    jnp.where(mix < 0.75, jax.random.uniform(k[1], minval=-jnp.pi, maxval=jnp.pi),
                              jax.random.uniform(k[1], minval=-1, maxval=1) * np.radians(30)))
    dist = jax.random.uniform(k[2], minval=0.15, maxval=0.30)

    def spot(robot):
        a = robot[2] + rel
        return robot[:2] + dist * jnp.array([jnp.cos(a), jnp.sin(a)])

    ball = spot(world.robot)
    bad = jnp.any(ball < 0.08) | jnp.any(ball > arena.SIZE - 0.08)
    centre = jnp.array([arena.SIZE / 2, arena.SIZE / 2,
                        jax.random.uniform(k[3], minval=-jnp.pi, maxval=jnp.pi)])
    robot = jnp.where(bad, centre, world.robot)
    ball = jnp.where(bad, spot(robot), ball)
    moving = jax.random.uniform(k[4]) < 0.25
    heading = jax.random.uniform(k[5], minval=-jnp.pi, maxval=jnp.pi)
    vel = jnp.where(moving, 0.015 * jnp.array([jnp.cos(heading), jnp.sin(heading)]), 0.0)
    return arena.State(robot, ball, vel), bad


def observe(world: arena.State):
    return jnp.array([arena.bearing(world),
                      ((jnp.abs(arena.bearing(world)) <= arena.FOV_H / 2)
                       & (jnp.linalg.norm(world.ball - world.robot[:2]) <= 1.0)).astype(float),
                      arena.gap(world)])


def record(key, world: arena.State):
    """What the robot's sensors give at one step."""
    k1, k2, k3 = jax.random.split(key, 3)
    rgb, hsv, vec = arena.camera(k1, world)
    x, visible = arena.target_x(k2, world)
    return {"robot": world.robot, "ball": world.ball, "ir": arena.infrared(k3, world),
            "rgb": rgb.reshape(-1), "hsv": vec, "x": x, "visible": visible}


def _teacher_step(carry: TeacherState, k):
    ks = jax.random.split(k, 5)
    glitch_start = (carry.glitch == 0) & (jax.random.uniform(ks[0]) < GLITCH_P)
    glitch = jnp.where(glitch_start, GLITCH_STEPS, carry.glitch)
    gcmd = jnp.where(glitch_start,
                     jnp.asarray(GLITCHES)[jax.random.randint(ks[1], (), 0, len(GLITCHES))],
                     carry.glitch_command)
    cmd = teacher_command(carry.seen, carry.stop, glitch, gcmd)
    obs = record(ks[2], carry.world)
    world = arena.drive(ks[3], carry.world, cmd)
    # Contact (seen with the teacher's latency) starts a 1 s stop; then a new episode.
    reached = (carry.stop < 0) & (carry.seen[0, 2] <= 0.01)
    stop = jnp.where(reached, STOP_STEPS, jnp.where(carry.stop >= 0, carry.stop - 1, -1))
    relocate = stop == 0
    placed, teleported = place_ball(ks[4], world)
    world = jax.tree_util.tree_map(lambda a, b: jnp.where(relocate, a, b), placed, world)
    stop = jnp.where(relocate, -1, stop)
    seen = jnp.concatenate([carry.seen[1:], observe(world)[None]], 0)
    out = {**obs, "command": cmd, "glitch": glitch > 0, "episode_end": relocate,
           "teleported": relocate & teleported}
    return TeacherState(world, seen, stop, jnp.maximum(glitch - 1, 0), gcmd), out


# The start state is an argument, not a constant of the program: one program per log length
# serves every seed (in this process and from the persistent compilation cache), where a
# program per seed took ~8 s to compile each time.
_teacher_run = jax.jit(lambda init, ks: jax.lax.scan(_teacher_step, init, ks))


def demonstration(seed: int, steps: int) -> dict[str, np.ndarray]:
    """One demonstration log of ``steps`` control steps (NumPy arrays keyed by field)."""
    key = jax.random.PRNGKey(seed)
    k0, k1, key = jax.random.split(key, 3)
    start = arena.State(jnp.array([arena.SIZE / 2, arena.SIZE / 2,
                                   jax.random.uniform(k0, minval=-jnp.pi, maxval=jnp.pi)]),
                        jnp.zeros(2), jnp.zeros(2))
    world, _ = place_ball(k1, start)
    seen = jnp.tile(observe(world), (LATENCY, 1))
    init = TeacherState(world, seen, jnp.int32(-1), jnp.int32(0), jnp.zeros(2))
    _, log = _teacher_run(init, jax.random.split(key, steps))
    log = {k: np.asarray(v) for k, v in log.items()}
    log["step"] = np.arange(steps)
    log["time"] = log["step"] * arena.DT
    return log


def checksum(log: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(log):
        h.update(k.encode())
        h.update(np.ascontiguousarray(log[k]).tobytes())
    return h.hexdigest()


def save(log: dict, path: Path) -> str:
    """Write ``log`` with its checksum, atomically: processes that start together (shard
    jobs, test workers) each find the whole file or none."""
    import io

    from esnsweep.runtime import store

    digest = checksum(log)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **log, sha256=np.array(digest))
    store.atomic_write_bytes(Path(path), buffer.getvalue())
    return digest


def load(path) -> dict:
    with np.load(path) as f:
        log = {k: f[k] for k in f.files if k != "sha256"}
        digest = str(f["sha256"])
    if checksum(log) != digest:
        raise ValueError(f"demonstration log {str(path)!r} does not match its checksum")
    return log


def target_histogram(log: dict, bins: int = 8) -> np.ndarray:
    """Fig. 6: counts of the target's horizontal image position over visible steps."""
    x = log["x"][log["visible"]]
    return np.histogram(x, bins=bins, range=(-1.0, 1.0))[0]


def figures(logs: dict, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    paths = []
    fig, axs = plt.subplots(1, len(logs), figsize=(4.2 * len(logs), 4))
    for ax, (name, log) in zip(np.atleast_1d(axs), logs.items()):
        ax.add_patch(plt.Rectangle((0, 0), arena.SIZE, arena.SIZE, fill=False, lw=2))
        for wid, centre, col in arena.PANELS:
            a, b = centre - arena.PANEL_HALF, centre + arena.PANEL_HALF
            seg = {0: ([a, b], [0, 0]), 1: ([1.2, 1.2], [a, b]), 2: ([a, b], [1.2, 1.2]),
                   3: ([0, 0], [a, b])}[wid]
            ax.plot(*seg, color=col, lw=6)
        r = log["robot"]
        ax.plot(r[:, 0], r[:, 1], color="black", lw=0.8, label="robot")
        ax.scatter(log["ball"][:, 0], log["ball"][:, 1], s=3, color="firebrick", label="ball")
        ends = log["episode_end"]
        ax.scatter(r[ends, 0], r[ends, 1], marker="x", color="C0", label="reached")
        ax.set_aspect("equal")
        ax.set_xlim(-0.05, 1.25)
        ax.set_ylim(-0.05, 1.25)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{name}: {len(r)} steps, {int(ends.sum())} episodes", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    paths.append(out / "arena_paths.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 3))
    edges = np.linspace(-1, 1, 9)
    for i, (name, log) in enumerate(logs.items()):
        h = target_histogram(log)
        ax.bar(edges[:-1] + 0.125 * (i + 0.5) - 0.125 + 0.0625, h, width=0.11, label=name,
               align="edge")
    ax.set_xlabel("horizontal target position in the image (-1 left, +1 right)")
    ax.set_ylabel("visible steps")
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(out / "target_histogram.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m esnsweep.studies.navigation.demonstrations",
                                 description="Write the two demonstration logs, the arena with "
                                 "the robot's paths and the Fig. 6 histogram.")
    ap.add_argument("out", nargs="?", default="results/navigation/demonstrations",
                    help="output folder (default: %(default)s)")
    out = Path(ap.parse_args(argv).out)
    out.mkdir(parents=True, exist_ok=True)
    logs, summary = {}, {}
    for seed, steps in LOG_STEPS.items():
        log = demonstration(seed, steps)
        name = f"log{seed}"
        logs[name] = log
        summary[name] = {"steps": steps, "sha256": save(log, out / f"{name}.npz"),
                         "episodes": int(log["episode_end"].sum()),
                         "visible_fraction": float(log["visible"].mean()),
                         "glitch_steps": int(log["glitch"].sum()),
                         "teleports": int(log["teleported"].sum()),
                         "target_histogram": target_histogram(log).tolist()}
    figures(logs, out)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
