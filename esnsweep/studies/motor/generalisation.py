"""Generalisation to a changed initial arm posture (docs/science/motor.md §A8). NumPy only.

A trained network's free run does not depend on the posture (there is no input); what
changes is how its outputs are turned back into a movement from a displaced start posture
``q0' = q*(t0) + m v`` (``q*(t0)`` the teacher posture at the step before the first free-run
output, so that m = 0 replays the trained start exactly):

    joint_abs: q(t) = decode(y(t))                  task_abs: q(t) = IK(decode(y(t)))
    joint_rel: q(t) = q0' + sum decode(y)           task_rel: q(t) = IK(FK(q0') + sum s0 y)

Joint limits (q1 in [-pi, pi], q2, q3 in [-150, 150] deg) are clipped and counted.

E_shape: the mean closest-point distance between the drawn path R = FK(q(t)) and the dense
target loop G after the best translation (ICP on translation only, 20 iterations from
mean(R) - mean(G)), divided by the figure's width 2a. Rotation is not removed: a rotated
eight counts as distorted. The kinematic floor is E_shape of the teacher's own joint steps
reconstructed from q0' (for joint_rel: the teacher's joint steps integrated from q0').
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from esnsweep.studies.motor import arm

MAGNITUDES = (0.0, 0.05, 0.1, 0.2, 0.4)
_s = 1 / np.sqrt(3.0)
DIRECTIONS = {
    "+q1": (1, 0, 0), "-q1": (-1, 0, 0), "+q2": (0, 1, 0), "-q2": (0, -1, 0),
    "+q3": (0, 0, 1), "-q3": (0, 0, -1), "+all": (_s, _s, _s), "-all": (-_s, -_s, -_s),
}
LIMITS = np.array([[-np.pi, np.pi], [-np.radians(150), np.radians(150)],
                   [-np.radians(150), np.radians(150)]])


def clip_to_limits(q: np.ndarray) -> tuple[np.ndarray, int]:
    clipped = np.clip(q, LIMITS[:, 0], LIMITS[:, 1])
    return clipped, int(np.sum(np.any(clipped != q, axis=-1)))


def _nearest(points: np.ndarray, tree):
    """Index of and distance to the nearest reference point (a ``cKDTree`` of them), for
    each point. (The dense points x references distance matrix took 15x longer: the
    report's posture test spent most of its time there.)"""
    dist, idx = tree.query(points)
    return idx, dist


def shape_error(path: np.ndarray, reference: np.ndarray, width: float, iterations: int = 20,
                both_ways: bool = False):
    """Translation-invariant mean closest-point distance of ``path`` to ``reference`` / width.
    ``both_ways``: the mean of that and of the reference's distance to the path (a path that
    stands still or draws part of the figure is then far from it, not at distance 0)."""
    from scipy.spatial import cKDTree

    path = path[np.all(np.isfinite(path), axis=1)]
    if len(path) == 0:
        return float("inf")
    # The translation is fitted against every 8th reference point (coarse is enough to find
    # nearest neighbours for the mean), the final distances against all of them.
    coarse = reference[::8]
    coarse_tree = cKDTree(coarse)
    tau = path.mean(0) - reference.mean(0)
    for _ in range(iterations):
        idx, _ = _nearest(path - tau, coarse_tree)
        new = (path - coarse[idx]).mean(0)
        done = np.max(np.abs(new - tau)) < 1e-9 * width
        tau = new
        if done:
            break
    _, dist = _nearest(path - tau, cKDTree(reference))
    forward = float(dist.mean() / width)
    if not both_ways:
        return forward
    _, back = _nearest(coarse, cKDTree(path - tau))
    return 0.5 * (forward + float(back.mean() / width))


def drift_per_loop(path: np.ndarray, period: int) -> float:
    if len(path) <= period:
        return float("nan")
    return float(np.mean(np.linalg.norm(path[period:] - path[:-period], axis=1)))


def postures(net, outputs: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, int]:
    """Posture sequence (T, 3) reproduced from ``outputs`` starting at ``q0``; unreachable
    task-space points are clipped to the workspace (counted with the joint-limit clips)."""
    t = net.extra  # the coding (arm.Teacher)
    geometry = _geometry(net)
    lengths = geometry.segment_lengths
    unreachable = 0
    with np.errstate(all="ignore"):
        if t.scheme == "joint_abs":
            q = t.decode(outputs)
        elif t.scheme == "joint_rel":
            q = q0 + np.cumsum(t.decode(outputs), axis=0)
        else:
            if t.scheme == "task_abs":
                p = t.decode(outputs)
            else:
                steps = outputs * t.step_length if t.normalisation == "unity" else t.decode(outputs)
                p = arm.forward_kinematics(q0, lengths) + np.cumsum(steps, axis=0)
            q, bad = arm.inverse_kinematics(np.nan_to_num(p, nan=0.0, posinf=1e6, neginf=-1e6),
                                            geometry)
            unreachable = int(bad.sum())
    q = np.nan_to_num(q, nan=0.0, posinf=np.pi, neginf=-np.pi)
    q, clipped = clip_to_limits(q)
    return q, clipped + unreachable


def _geometry(net) -> arm.ArmGeometry:
    r = net.row
    return arm.ArmGeometry(tuple(float(v) for v in r["segment_lengths"]),
                           float(r["end_orientation"]), int(r["elbow"]))


def evaluate(net, outputs: np.ndarray, magnitudes=MAGNITUDES, directions=DIRECTIONS,
             both_ways: bool = False):
    """E_shape and drift of one network for every displacement; a DataFrame (``both_ways``:
    see :func:`shape_error`)."""
    t = net.extra  # the coding (arm.Teacher)
    lengths = _geometry(net).segment_lengths
    period = t.points.shape[0]
    first = net.washout + net.sampling + 1
    q_star = t.postures[(first - 1) % period]
    width = 2.0 * float(net.row["figure_half_width"])
    reference = arm.dense_figure_eight(arm.FigureEight(
        (float(net.row["figure_center_x"]), float(net.row["figure_center_y"])),
        float(net.row["figure_half_width"]), float(net.row["figure_half_height"])), 4000)
    rows = []
    base = None
    for m in magnitudes:
        for name, v in (directions.items() if m > 0 else [("none", (0, 0, 0))]):
            q0 = q_star + m * np.asarray(v, float)
            q, clipped = postures(net, outputs, q0)
            # Absolute codings ignore the start posture, and task_rel only translates the
            # path (translation-invariant E_shape) unless clipping changed it: reuse m = 0.
            if base is not None and clipped == base["clipped_steps"] and (
                t.scheme in ("joint_abs", "task_abs") or (t.scheme == "task_rel" and clipped == 0)
            ):
                rows.append({**base, "magnitude": m, "direction": name})
                continue
            path = arm.forward_kinematics(q, lengths)
            row = {"magnitude": m, "direction": name, "clipped_steps": clipped,
                   "e_shape": shape_error(path, reference, width, both_ways=both_ways),
                   "drift_px": drift_per_loop(path, period)}
            base = base or row
            rows.append(row)
    return pd.DataFrame(rows)


def kinematic_floor(net, magnitudes=MAGNITUDES, directions=DIRECTIONS) -> pd.DataFrame:
    """E_shape of a perfect network of the same coding: the teacher's own coded outputs over
    the test window, reconstructed from the displaced postures. For joint_rel this integrates
    the teacher's joint steps (the rotation of a base offset distorts the eight); absolute
    codings return to the learned path (0); task_rel only translates, but its unit step
    directions drop the small chord-length variation of the resampled eight, so even a
    perfect task_rel network drifts slightly per loop (about 1 % of the width at P = 20)."""
    t = net.extra  # the coding (arm.Teacher)
    period = t.points.shape[0]
    first = net.washout + net.sampling + 1
    outputs = t.loop[np.arange(first, first + net.test) % period]
    return evaluate(net, outputs, magnitudes, directions)


def study(df: pd.DataFrame, sample: int = 100, seed: int = 0, whole=None) -> pd.DataFrame:
    """§A8 on a results table: per scheme, the best network, ``sample`` random networks with
    NRMSE below the scheme's median, and the kinematic floor. One row per (scheme, group,
    network, magnitude, direction). Rebuilds networks, so it imports JAX via ``rebuild``.
    ``whole(rows)``: the whole rows of the networks replayed, where ``df`` holds only some
    columns (``network_id``, ``scheme``, ``status``, ``nrmse``: a report's table)."""
    from esnsweep.runtime.rebuilding import free_run
    from esnsweep.runtime.rebuilding import rebuild

    rng = np.random.default_rng(seed)
    frames = []
    ok = df["status"] == "ok"
    for scheme, nrmse in df.loc[ok, "nrmse"].groupby(df.loc[ok, "scheme"], sort=True):
        below = nrmse[nrmse < nrmse.median()]
        pick = below.index[rng.choice(len(below), size=min(sample, len(below)), replace=False)]
        chosen = df.loc[[nrmse.idxmin(), *pick]]
        chosen = chosen if whole is None else whole(chosen)
        best, picked = chosen.iloc[0], [r for _, r in chosen.iloc[1:].iterrows()]
        net = None
        for group, rows in (("best", [best]), ("below-median sample", picked)):
            for row in rows:
                net = rebuild(row)
                e = evaluate(net, free_run(net))
                e.insert(0, "network_id", int(row["network_id"]))
                e.insert(0, "group", group)
                e.insert(0, "scheme", scheme)
                frames.append(e)
        f = kinematic_floor(net)
        f.insert(0, "network_id", -1)
        f.insert(0, "group", "kinematic floor")
        f.insert(0, "scheme", scheme)
        frames.append(f)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def summary(results: pd.DataFrame) -> pd.DataFrame:
    """Median / 90 % / max of E_shape (in % of the figure's width) per scheme, group, magnitude."""
    g = results.groupby(["scheme", "group", "magnitude"])["e_shape"]
    out = pd.DataFrame({"networks": results.groupby(["scheme", "group", "magnitude"])["network_id"].nunique(),
                        "median_pct": g.median() * 100, "p90_pct": g.quantile(0.9) * 100,
                        "max_pct": g.max() * 100})
    return out.reset_index()
