"""Full grid vs Sobol' design vs batched Optuna search on motor-primitive set 2's space
(spectral radius 0.4..1.0, 10..20 units, feedback range 1e-15..1 log-uniform, task_rel), in
one process and session, plus one Optuna round of 256 trials through the engine vs the same
256 trials through Optuna's own ``study.optimize`` calling the engine one trial at a time:

    python benchmarks/search.py               # (a) 30,800 grid, (b) 4,096 Sobol', (c) 2,048 TPE
    python benchmarks/search.py --quick       # 1/8 of each: a smoke run

Prints the best NRMSE and the median of the best 1 % of networks found by each, with wall
times (warm compilation cache: a warm-up run fills it first), and writes
``benchmarks/out/search-*.json``. The grid and the design run through the worker processes
(``workers=auto``); the search evaluates each round in this process (one core).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

import esnsweep

HERE = Path(__file__).resolve().parent
RANGES = ["grid.spectral_radius={low: 0.4, high: 1.0}", "grid.n_units={low: 10, high: 20}",
          "grid.feedback_range={low: 1e-15, high: 1, log: true}"]
QUIET = ["report=false", "progress=false"]


def scores(df) -> dict:
    ok = np.sort(df.loc[df["status"] == "ok", "nrmse"].to_numpy())
    top = max(1, len(df) // 100)
    return {"networks": len(df), "ok": int(len(ok)), "best_nrmse": float(ok[0]),
            "median_best_1pct": float(np.median(ok[:top]))}


def timed(label, fn) -> tuple[dict, float]:
    t0 = time.perf_counter()
    df = fn()
    wall = time.perf_counter() - t0
    out = {**scores(df), "wall_s": wall}
    print(f"{label:<34} {out['networks']:>7,} networks {wall:7.1f} s   best {out['best_nrmse']:.4g}"
          f"   median of best 1 % {out['median_best_1pct']:.4g}", flush=True)
    return out, wall


def one_round_vs_optimize(trials: int, folder: Path) -> dict:
    """The same ``trials`` points: one batched engine job vs study.optimize, one at a time."""
    import optuna

    from esnsweep.core import engine
    from esnsweep.runtime import config, search, studies

    cfg = config.validate(config.compose(["sweep=motor_primitives/set2", "search=optuna",
                                          "grid.replicates=1", *RANGES, *QUIET,
                                          f"output_dir={folder}"]))
    dists, fixed = search.space(cfg.grid)
    data = studies.get("motor_primitives").build(cfg.task, cfg.esn, cfg.seed)
    eng = engine.Engine(cfg, data)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    asked = [study.ask(dists) for _ in range(trials)]
    points = [(t.number, dict(t.params)) for t in asked]
    eng.run(search.trial_table(points[:8], fixed, 1, "independent"))  # compile every size
    for n in range(10, 21):
        eng.run(search.trial_table([(0, {**points[0][1], "n_units": n})], fixed, 1,
                                   "independent"))
    t0 = time.perf_counter()
    rows = eng.run(search.trial_table(points, fixed, 1, "independent"))
    for t in asked:
        study.tell(t, float(rows.loc[rows["design_point"] == t.number, "nrmse"].iloc[0]))
    batched = time.perf_counter() - t0

    one = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _, params in points:
        one.enqueue_trial(params)

    def objective(trial):
        params = {k: trial.suggest_float(k, d.low, d.high, log=d.log) if k != "n_units"
                  else trial.suggest_int(k, d.low, d.high) for k, d in dists.items()}
        r = eng.run(search.trial_table([(trial.number, params)], fixed, 1, "independent"))
        return float(r["nrmse"].iloc[0])

    t0 = time.perf_counter()
    one.optimize(objective, n_trials=trials)
    sequential = time.perf_counter() - t0
    same = all(a.params == b.params for a, b in zip(study.trials, one.trials))
    agree = np.allclose([t.value for t in study.trials], [t.value for t in one.trials],
                        rtol=0, atol=0, equal_nan=True)
    eng.close()
    print(f"one round of {trials} trials: batched engine job {batched:.2f} s, study.optimize one "
          f"trial at a time {sequential:.2f} s = {sequential / batched:.1f}x (same trials: "
          f"{same}, same values: {agree})", flush=True)
    return {"trials": trials, "batched_s": batched, "sequential_s": sequential,
            "ratio": sequential / batched, "same_trials": same, "same_values": bool(agree)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true")
    a = p.parse_args()
    k = 8 if a.quick else 1
    tmp = Path(tempfile.mkdtemp(prefix="esnsweep-search-"))
    print(f"warming the compilation cache ... ({tmp})", flush=True)
    esnsweep.run("motor_primitives/set2", [*QUIET, "grid.replicates=1", f"output_dir={tmp}/w"])
    out = {"quick": a.quick}
    out["grid"], _ = timed("(a) full grid", lambda: esnsweep.run(
        "motor_primitives/set2", [*QUIET, f"grid.replicates={20 // k if k > 1 else 20}",
                                  f"output_dir={tmp}/grid"]))
    out["sobol"], _ = timed("(b) Sobol' design", lambda: esnsweep.run(
        "motor_primitives/set2", [*QUIET, *RANGES, "grid.design=sobol",
                                  f"grid.samples={4096 // k}", "grid.replicates=1",
                                  f"output_dir={tmp}/sobol"]))
    out["optuna"], _ = timed("(c) batched Optuna (TPE)", lambda: esnsweep.run(
        "motor_primitives/set2", [*QUIET, *RANGES, "search=optuna",
                                  f"search.trials={2048 // k}", f"search.batch={256 // k}",
                                  "grid.replicates=1", f"output_dir={tmp}/optuna"]))
    out["round"] = one_round_vs_optimize(256 // k, tmp / "round")
    target = HERE / "out"
    target.mkdir(exist_ok=True)
    path = target / f"search-{time.strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps(out, indent=1))
    print(f"-> {path}")


if __name__ == "__main__":
    main()
