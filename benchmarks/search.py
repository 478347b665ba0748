"""Full grid vs Sobol' design vs batched Optuna search on motor-primitive set 2's space
(spectral radius 0.4..1.0, 10..20 units, feedback range 1e-15..1 log-uniform, task_rel), in
one process and session, plus one Optuna round of 256 trials through the engine vs the same
256 trials through Optuna's own ``study.optimize`` calling the engine one trial at a time:

    python benchmarks/search.py               # (a) 30,800 grid, (b) 4,096 Sobol', (c) 2,048
                                              # batched TPE, (d) Optuna's TPE, (e) CMA-ES
    python benchmarks/search.py --quick       # 1/8 of each: a smoke run

Prints the best NRMSE and the median of the best 1 % of networks found by each, with wall
times (warm compilation cache: a warm-up run fills it first), and writes
``benchmarks/out/search-*.json``. The grid and the design run through the worker processes
(``workers=auto``); a search evaluates each round in this process (one core) and is split
into its stages: engine (compile + compute), storage (the Optuna journal's writes and
reads), sampler (asks and tells), rows (the round's network table, study columns, the
parquet part) and setup, with its wall time as a multiple of its engine time. Then a search
in the field's regime (NARMA10 at N = 200, where a trial's engine time is ~40 ms, not ~1 ms)
with both TPEs. Last, each sampler's cost per trial against the number of completed trials
it learns from (256 .. 10,000, synthetic values): Optuna's per ask, ``batch_tpe``'s per trial
of a round of 256.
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


MOTOR = ["sweep=motor_primitives/set2", "search=optuna", *RANGES, *QUIET]


def searched(label: str, overrides: list[str], folder: Path, base=MOTOR) -> dict:
    """A search of ``base`` run through ``esnsweep.runtime.search`` so its stage split comes
    back."""
    from esnsweep.runtime import config, search

    cfg = config.validate(config.compose([*base, *overrides, f"output_dir={folder}"]))
    run: dict = {}
    scored, _ = timed(label, lambda: (run.update(search.run(cfg, log=lambda *a: None)),
                                      esnsweep.load_results(folder))[1])
    stage = run["stage_s"]
    ratio = run["wall_time_s"] / stage["engine"]
    print("    " + ", ".join(f"{k} {v:.2f} s" for k, v in sorted(stage.items(),
                                                              key=lambda kv: -kv[1]))
          + f"; wall {run['wall_time_s']:.2f} s = {ratio:.2f}x engine "
          f"(compile {run['compile_s']:.2f} s of it)", flush=True)
    return {**scored, "stage_s": stage, "wall_over_engine": ratio}


FIELD = ["sweep=benchmarks/narma10", "search=optuna", "grid.n_units=[200]", "grid.replicates=1",
         "grid.spectral_radius={low: 0.5, high: 1.3}", "grid.leak_rate={low: 0.1, high: 1.0}",
         "grid.input_scaling={low: 0.05, high: 1.5, log: true}", *QUIET]


def field_search(trials: int, batch: int, folder: Path) -> dict:
    """A search in the field's regime: NARMA10 at N = 200 over spectral radius, leak rate
    and input scaling, with ``batch_tpe`` and with Optuna's TPE; wall time over engine time."""
    from esnsweep.runtime import config, search

    search.run(config.validate(config.compose([*FIELD, "search.trials=16", "search.batch=16",
                                               f"output_dir={folder}/warm"])),
               log=lambda *a: None)  # the compilation cache
    return {sampler: searched(f"(f) NARMA10, N = 200, {sampler}",
                              [f"search.trials={trials}", f"search.batch={batch}",
                               f"search.sampler={sampler}"], folder / sampler, FIELD)
            for sampler in ("batch_tpe", "tpe")}


def sampler_cost(sizes=(256, 2048, 10_000), batch: int = 256) -> dict:
    """Milliseconds per ask (and tell) of each sampler once ``n`` trials are complete, values
    synthetic: what a round costs late in a long search. TPE, QMC and random read only the
    trials' parameters and values, so their studies are filled directly; CMA-ES keeps its
    state in the trials it asked, so its study is grown by its own asks, in rounds."""
    import optuna
    from optuna.trial import create_trial

    from esnsweep.runtime import batch_tpe, config, search

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    res: dict = {}
    cfg = config.validate(config.compose(["sweep=motor_primitives/set2", "search=optuna",
                                          *RANGES, *QUIET]))
    dists, _ = search.space(cfg.grid)
    space = batch_tpe.Space(dists)
    rng = np.random.default_rng(0)
    for n in sizes:
        x, y = space.uniform(rng, n), rng.random(n)
        t0 = time.perf_counter()
        batch_tpe.propose(space, x, y, batch, np.random.default_rng(1))
        res.setdefault("batch_tpe", {})[n] = (time.perf_counter() - t0) / batch * 1e3
    print(f"sampler batch_tpe ms per trial (rounds of {batch}) after " + ", ".join(
        f"{n:,}: {res['batch_tpe'][n]:.2f}" for n in sizes) + " completed trials", flush=True)
    for name in ("tpe", "cmaes", "qmc", "random"):
        cfg = config.validate(config.compose(["sweep=motor_primitives/set2", "search=optuna",
                                              *RANGES, *QUIET, f"search.sampler={name}",
                                              f"search.batch={batch}"]))
        dists, _ = search.space(cfg.grid)
        rng = np.random.default_rng(0)
        study = optuna.create_study(sampler=search.make_sampler(cfg))
        for n in sizes:
            while len(study.trials) < n:
                k = min(batch, n - len(study.trials))
                if name == "cmaes":
                    for t in [study.ask(dists) for _ in range(k)]:
                        study.tell(t, float(rng.random()))
                    continue
                study.add_trials([create_trial(
                    params={"spectral_radius": rng.uniform(0.4, 1.0),
                            "n_units": int(rng.integers(10, 21)),
                            "feedback_range": 10 ** rng.uniform(-15, 0)},
                    distributions=dists, value=float(rng.random())) for _ in range(k)])
            asks = 64 if n < 5000 else 16
            t0 = time.perf_counter()
            for t in [study.ask(dists) for _ in range(asks)]:
                study.tell(t, float(rng.random()))
            res.setdefault(name, {})[n] = (time.perf_counter() - t0) / asks * 1e3
        print(f"sampler {name:<7} ms per ask after " + ", ".join(
            f"{n:,}: {res[name][n]:.1f}" for n in sizes) + " completed trials", flush=True)
    return res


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
    res: dict = {"quick": a.quick}
    res["grid"], _ = timed("(a) full grid", lambda: esnsweep.run(
        "motor_primitives/set2", [*QUIET, f"grid.replicates={20 // k if k > 1 else 20}",
                                  f"output_dir={tmp}/grid"]))
    res["sobol"], _ = timed("(b) Sobol' design", lambda: esnsweep.run(
        "motor_primitives/set2", [*QUIET, *RANGES, "grid.design=sobol",
                                  f"grid.samples={4096 // k}", "grid.replicates=1",
                                  f"output_dir={tmp}/sobol"]))
    rounds = [f"search.trials={2048 // k}", f"search.batch={256 // k}", "grid.replicates=1"]
    res["batch_tpe"] = searched("(c) search, batched TPE", rounds, tmp / "batch_tpe")
    res["optuna"] = searched("(d) search, Optuna's TPE", [*rounds, "search.sampler=tpe"],
                             tmp / "optuna")
    res["cmaes"] = searched("(e) search, Optuna's CMA-ES", [*rounds, "search.sampler=cmaes"],
                            tmp / "cmaes")
    res["round"] = one_round_vs_optimize(256 // k, tmp / "round")
    res["field"] = field_search(512 // k, 128 // k, tmp / "field")
    res["sampler_ms_per_ask"] = sampler_cost((256, 2048) if a.quick else (256, 2048, 10_000))
    target = HERE / "out"
    target.mkdir(exist_ok=True)
    path = target / f"search-{time.strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps(res, indent=1))
    print(f"-> {path}")


if __name__ == "__main__":
    main()
