"""A hyperparameter search on NARMA10 three ways, in one run, on the same normalised series
and the same space (spectral radius, leak rate, input scaling, ridge; N = 100):

    reservoirpy   ReservoirPy's documented workflow with Optuna (its tutorial "Hyperparameter
                  search with Optuna"): an objective that builds Reservoir >> Ridge for a
                  trial's values, fits and scores ``instances`` reservoirs (different seeds)
                  and returns their mean NRMSE; ``study.optimize`` in one process per core,
                  the processes sharing a JournalStorage file
    esnsweep      search=optuna, TPE: each round of ``batch`` trials x ``instances``
                  reservoirs is one batched engine job
    grid          the same number of networks as a grid (4 values per axis)

    python benchmarks/reservoirpy_search.py               # 128 trials x 3 reservoirs
    python benchmarks/reservoirpy_search.py --trials 32   # a quick look

Prints wall time, networks, the best single network's test NRMSE, the best trial's value
(a trial: its reservoirs' mean for ReservoirPy, median for esnsweep), the best point
rescored on 20 fresh reservoirs, and peak RSS;
writes ``benchmarks/out/reservoirpy-search.json``. Needs ``pip install -e '.[bench]'``.
NRMSE = sqrt(MSE / var(target)) over the 800 test steps for all three.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

TASK = {"source": "narma", "washout": 200, "train": 3000, "test": 800, "length": 4000}
SPACE = {"spectral_radius": (0.1, 2.0), "leak_rate": (0.05, 1.0), "input_scaling": (0.05, 2.0),
         "ridge": (1e-9, 1e-3)}
UNITS, CONNECTIVITY = 100, 0.1


def _data():
    from esnsweep.runtime import config
    from esnsweep.studies.series import task as task_mod

    cfg = config.validate(config.compose(["sweep=series", *(f"task.{k}={v}"
                                                            for k, v in TASK.items())]))
    return task_mod.build(cfg.task, 0)


def _rpy_worker(args):
    """One process of ReservoirPy's Optuna workflow: ``study.optimize`` on the shared study."""
    storage_path, study_name, trials, instances, seed = args
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    from reservoirpy_peer import reservoirpy_nrmse

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    data = _data()
    study = optuna.load_study(study_name=study_name,
                              storage=JournalStorage(JournalFileBackend(storage_path)),
                              sampler=optuna.samplers.TPESampler(seed=seed))
    best = []

    def objective(trial):
        hp = {k: trial.suggest_float(k, lo, hi, log=True) for k, (lo, hi) in SPACE.items()}
        scores = [reservoirpy_nrmse(data, UNITS, hp["leak_rate"], hp["spectral_radius"],
                                    hp["input_scaling"], CONNECTIVITY, hp["ridge"],
                                    seed=1000 * trial.number + i) for i in range(instances)]
        best.append(min(scores))
        return float(np.mean(scores))

    study.optimize(objective, n_trials=trials)
    return min(best) if best else float("inf")


def reservoirpy_search(trials: int, instances: int, folder: Path) -> dict:
    import optuna
    from joblib import Parallel, delayed
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    cores = os.cpu_count() or 1
    path = str(folder / "rpy-journal.log")
    name = "reservoirpy-narma10"
    optuna.create_study(study_name=name, direction="minimize",
                        storage=JournalStorage(JournalFileBackend(path)))
    share = [trials // cores + (1 if i < trials % cores else 0) for i in range(cores)]
    t0 = time.perf_counter()
    best = Parallel(n_jobs=cores)(delayed(_rpy_worker)((path, name, n, instances, i))
                                  for i, n in enumerate(share) if n)
    wall = time.perf_counter() - t0
    study = optuna.load_study(study_name=name, storage=JournalStorage(JournalFileBackend(path)))
    return {"wall_s": wall, "networks": trials * instances, "best_nrmse": float(min(best)),
            "best_trial": float(study.best_value), "best_params": study.best_params,
            "processes": cores}


def balanced_factors(n: int, k: int) -> list[int]:
    """``k`` counts whose product is ``n``, as equal as its prime factors allow (the grid's
    values per axis: 128 = 4 x 4 x 4 x 2)."""
    primes, m, f = [], n, 2
    while m > 1:
        while m % f == 0:
            primes.append(f)
            m //= f
        f += 1
    counts = [1] * k
    for prime in sorted(primes, reverse=True):
        counts[counts.index(min(counts))] *= prime
    return sorted(counts, reverse=True)


def esnsweep_runs(trials: int, instances: int, batch: int, folder: Path) -> dict:
    import esnsweep

    ranges = [f"grid.{k}={{low: {lo}, high: {hi}, log: true}}" for k, (lo, hi) in SPACE.items()]
    common = [f"task.{k}={v}" for k, v in TASK.items()] + [
        f"grid.n_units=[{UNITS}]", f"grid.connectivity=[{CONNECTIVITY}]",
        "grid.feedback_range=[0.0]", "grid.input_bias=[0.0]", "report=false", "progress=false"]
    out = {}
    t0 = time.perf_counter()
    df = esnsweep.run("series", [*common, *ranges, "search=optuna", f"search.trials={trials}",
                                 f"search.batch={batch}", f"grid.replicates={instances}",
                                 f"output_dir={folder / 'search'}"])
    wall = time.perf_counter() - t0
    values = df[df["status"] == "ok"].groupby("trial_number")["nrmse"].median()
    top = df[df["trial_number"] == values.idxmin()].iloc[0]
    out["esnsweep search"] = {"wall_s": wall, "networks": len(df),
                              "best_nrmse": float(df["nrmse"].min()),
                              "best_trial": float(values.min()),
                              "best_params": {k: float(top[k]) for k in SPACE}}
    axes = []
    for (k, (lo, hi)), count in zip(SPACE.items(), balanced_factors(trials, len(SPACE))):
        values = np.geomspace(lo, hi, count)
        axes.append(f"grid.{k}=[{','.join(f'{v:.6g}' for v in values)}]")
    t0 = time.perf_counter()
    df = esnsweep.run("series", [*common, *axes, f"grid.replicates={instances}",
                                 f"output_dir={folder / 'grid'}"])
    wall = time.perf_counter() - t0
    cells = df[df["status"] == "ok"].groupby("design_point")["nrmse"].median()
    top = df[df["design_point"] == cells.idxmin()].iloc[0]
    out["esnsweep grid"] = {"wall_s": wall, "networks": len(df),
                            "best_nrmse": float(df["nrmse"].min()),
                            "best_trial": float(cells.min()),
                            "best_params": {k: float(top[k]) for k in SPACE}}
    return out


def rescored(params: dict, count: int = 20) -> float:
    """The median test NRMSE of ``count`` fresh reservoirs (streams no search used) at a
    search's best point: a best trial's own value is the minimum over many noisy trials,
    optimistic by construction."""
    import esnsweep

    rows = esnsweep.sweep(source=TASK["source"], task={k: v for k, v in TASK.items()
                                                        if k != "source"},
                          grid={"n_units": [UNITS], "connectivity": [CONNECTIVITY],
                                "feedback_range": [0.0], "input_bias": [0.0], "replicates": count,
                                "stream_offset": 10**6, **{k: [v] for k, v in params.items()}})
    return float(np.median(rows["nrmse"]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--trials", type=int, default=128)
    p.add_argument("--instances", type=int, default=3, help="reservoirs per trial")
    p.add_argument("--batch", type=int, default=16, help="esnsweep's trials per round")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        # A warm-up fills the compilation cache, so esnsweep's timings are of running.
        esnsweep_runs(8, 1, 8, folder / "warm")
        results = esnsweep_runs(a.trials, a.instances, a.batch, folder)
        rss_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        results["reservoirpy (optuna, joblib)"] = reservoirpy_search(a.trials, a.instances, folder)
        rss_children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    for r in results.values():
        r["rescored"] = rescored(r["best_params"])
    results["esnsweep search"]["peak_rss_mib"] = results["esnsweep grid"]["peak_rss_mib"] = rss_self
    results["reservoirpy (optuna, joblib)"]["peak_rss_mib"] = rss_children
    base = results["reservoirpy (optuna, joblib)"]["wall_s"]
    print(f"NARMA10, N = {UNITS}, {a.trials} trials x {a.instances} reservoirs "
          f"({a.trials * a.instances} networks), {os.cpu_count()} cores")
    print(f"{'':<30} {'networks':>9} {'wall s':>8} {'speed-up':>9} {'best NRMSE':>11} "
          f"{'best trial':>11} {'rescored':>9} {'peak RSS MiB':>13}")
    for name, r in results.items():
        print(f"{name:<30} {r['networks']:>9,} {r['wall_s']:>8.1f} {base / r['wall_s']:>8.1f}x "
              f"{r['best_nrmse']:>11.4f} {r['best_trial']:>11.4f} {r['rescored']:>9.4f} "
              f"{r['peak_rss_mib']:>13.0f}")
    print("rescored: the median test NRMSE of 20 fresh reservoirs at each best point")
    out = HERE / "out"
    out.mkdir(exist_ok=True)
    (out / "reservoirpy-search.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
