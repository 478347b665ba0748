"""The grid the field sweeps, three ways, in one run: NARMA10 over 4 spectral radii x 2 leak
rates x 5 ridge values (1e-8 .. 1) x 16 common-paired reservoirs = 640 rows per size.

    python benchmarks/run.py --task field-grid                 # N = 200 .. 2,000 (~20 min)
    python benchmarks/run.py --task field-grid --sizes 1000    # one size
    python benchmarks/run.py --task field-grid --no-peer       # without ReservoirPy

Cells: N in {200, 500, 1,000, 2,000} at connectivity 0.01, and 0.1 at N <= 500. Per cell:

- **esnsweep** through its command line, exactly as a user types it (``esnsweep
  sweep=benchmarks/narma10 grid.n_units=[N] ... grid.pairing=common``, every core: its
  worker processes), after a run of 2 replicates into another folder has filled the
  compilation cache: the wall time of the second command (start-up, grid, draws, radii,
  harvests, ridge ladders, metrics, parquet), and the peak RSS of its largest process.
- **loop**: a skilled user's one-core NumPy + scipy.sparse loop that reuses everything the
  grid shares: each reservoir drawn once (CSR) and its radius once (ARPACK), each (radius,
  leak) harvested once (a CSR product per step), each harvest's centred Gram matrix once,
  each ridge value one Cholesky solve.
- **ReservoirPy** as its hyperparameter tutorial uses it: a ``Reservoir >> Ridge`` per row,
  a process per core (joblib), on a sample of the rows; its 640-row time is that rate times
  640 (imports and each process's first network excluded).

The per-stage split (seconds per harvest, in a process held to one core) puts the engine's stages, each jitted
alone over its micro-batch exactly as the engine runs them (draw, radius, harvest, Gram,
the ridge values' solves), beside the loop's. The three compare on their NRMSE
distributions (the best cell's median test NRMSE), not network by network: each draws its
own reservoirs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

import numpy as np  # noqa: E402

import esnsweep  # noqa: E402,F401  (one BLAS thread per process, before numpy's first use)

SIZES = (200, 500, 1000, 2000)
RADII = (0.7, 0.9, 1.0, 1.1)
LEAKS = (0.3, 1.0)
RIDGES = (1e-8, 1e-6, 1e-4, 1e-2, 1.0)
INPUT_SCALING = 0.5
REPLICATES = 16
ROWS = len(RADII) * len(LEAKS) * len(RIDGES) * REPLICATES
# ReservoirPy rows per core per cell (its rate; the 640-row time is projected from it).
PEER_ROWS = {200: 8, 500: 4, 1000: 2, 2000: 1}


def cells(sizes) -> list[tuple[int, float]]:
    return [(n, c) for n in sizes for c in ((0.01, 0.1) if n <= 500 else (0.01,))]


def overrides(n: int, c: float, replicates: int, folder: Path) -> list[str]:
    def values(v):
        return "[" + ",".join(repr(float(x)) for x in v) + "]"

    return ["sweep=benchmarks/narma10", f"grid.n_units=[{n}]", f"grid.connectivity=[{c}]",
            f"grid.spectral_radius={values(RADII)}", f"grid.leak_rate={values(LEAKS)}",
            f"grid.input_scaling=[{INPUT_SCALING}]", f"grid.ridge={values(RIDGES)}",
            f"grid.replicates={replicates}", "grid.pairing=common", "report=false",
            "progress=false", "overwrite=true", f"output_dir={folder}"]


_MEASURED = ("import resource, subprocess, sys; rc = subprocess.call(sys.argv[1:]); "
             "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); "
             "sys.exit(rc)")


def command_line(args: list[str]) -> tuple[float, float]:
    """``(wall s, peak RSS MiB of its largest process)`` of ``esnsweep *args``."""
    cmd = [sys.executable, "-c", _MEASURED, sys.executable, "-m", "esnsweep", *args]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"esnsweep failed ({out.returncode}): {out.stderr[-2000:]}")
    return wall, int(out.stderr.strip().splitlines()[-1]) / 1024


def best_cell(df, nrmse: str = "nrmse") -> tuple[float, tuple]:
    """The lowest median test NRMSE over the (radius, leak, ridge) cells, and its cell."""
    med = df.groupby(["spectral_radius", "leak_rate", "ridge"])[nrmse].median()
    return float(med.min()), tuple(float(v) for v in med.idxmin())


def engine_cli(n: int, c: float, workdir: Path) -> dict:
    import pandas as pd

    command_line(overrides(n, c, 2, workdir / "fill"))  # fills the compilation cache
    folder = workdir / "grid"
    wall, rss = command_line(overrides(n, c, REPLICATES, folder))
    df = pd.read_parquet(folder)
    best, cell = best_cell(df)
    return {"wall_s": wall, "rss_mib": rss, "rows": len(df), "best": best, "cell": cell,
            "status_ok": int((df["status"] == "ok").sum()),
            "matrix": str(df["reservoir_matrix"].iloc[0]),
            "width": int(df["sparse_row_width"].iloc[0])}


def engine_stages(n: int, c: float, workdir: Path) -> dict:
    """Seconds per harvest (one core) of the engine's stages, each jitted alone over one
    micro-batch of the grid's first harvests, exactly the engine's functions; the radius
    per raw reservoir spread over its harvests, as the engine computes it (once per
    reservoir under common pairing); ``program``: the engine's whole ladder program (draw,
    harvest, Gram, solves, scores) plus that radius."""
    import jax
    from roofline import best_of  # fastest of timed calls after a warm-up

    from esnsweep.core import engine, esn, grid, sequences, settings
    from esnsweep.runtime import config, studies

    cfg = config.validate(config.compose(overrides(n, c, REPLICATES, workdir / "stages")))
    data = studies.task_data(cfg)
    eng = engine.Engine(cfg, data)
    table = grid.build(cfg.grid, cfg.seed)
    n_pad, width = settings.bucket_codes(table, cfg.esn["matrix"])[1][0]
    s = eng.settings(n_pad, width)
    micro = eng.batch_shape(n_pad, width)[0]
    first, *_ = engine.ladder_groups(table, eng.slots)
    p = eng.params(table.iloc[first[:micro]], micro)
    sh = engine.shared_arrays(data)
    ridges = jax.numpy.asarray(RIDGES)

    radius = engine.radius_runner(s, micro)
    draw = jax.jit(jax.vmap(lambda p, r, t: esn.make_weights(p, s, (r, t))))
    harvest = jax.jit(jax.vmap(lambda w, p: sequences.harvest(w, p, sh, s)))
    gram = jax.jit(jax.vmap(lambda x: sequences.normal_equations(
        sequences._scoring_rows(x, sh, s)[0], sh.train_targets, s)))
    solves = jax.jit(jax.vmap(lambda g, p: jax.vmap(
        lambda r: sequences.solve(g, p.n_units, s, r)[0])(ridges)))
    program = jax.jit(jax.vmap(lambda p, r, t: sequences.run_ladder(
        p, ridges, len(RIDGES), sh, s, (r, t))))

    rho, redraws = radius(p)
    w = draw(p, rho, redraws)
    x = harvest(w, p)
    g = gram(x)
    out = {"draw": best_of(lambda: draw(p, rho, redraws)), "radius": best_of(lambda: radius(p)),
           "harvest": best_of(lambda: harvest(w, p)), "gram": best_of(lambda: gram(x)),
           "solves": best_of(lambda: solves(g, p))}
    # a radius per raw reservoir, shared by its (radius, leak) harvests (common pairing)
    out["radius"] /= len(RADII) * len(LEAKS)
    out["program"] = best_of(lambda: program(p, rho, redraws)) + out["radius"]
    return {k: v / micro for k, v in out.items()}


def numpy_loop(data, n: int, c: float) -> dict:
    """The reuse-everything one-core loop: stage seconds (totals over the cell's 640 rows),
    wall, and its best cell's median NRMSE."""
    import pandas as pd
    import scipy.linalg
    import scipy.sparse
    import scipy.sparse.linalg
    import scipy.stats

    sys.path.insert(0, str(HERE.parent / "tests"))
    from reservoirpy_peer import nrmse, split

    u, y, washout, n_train, n_test = split(data)
    u, y = u[:, 0], y[:, :]
    steps = washout + n_train + n_test
    train = slice(washout, washout + n_train)
    test = slice(washout + n_train, steps)
    t = dict.fromkeys(("draw", "radius", "harvest", "gram", "solves"), 0.0)
    rows = []
    t_all = time.perf_counter()
    for r in range(REPLICATES):
        t0 = time.perf_counter()
        rng = np.random.default_rng(r)
        w0 = scipy.sparse.random(n, n, density=c, format="csr", random_state=rng,
                                 data_rvs=scipy.stats.uniform(-1, 2).rvs)
        w_in = rng.uniform(-1, 1, n)
        t1 = time.perf_counter()
        rho = abs(scipy.sparse.linalg.eigs(w0, k=1, which="LM", return_eigenvectors=False,
                                           tol=1e-8)[0])
        t["draw"] += t1 - t0
        t["radius"] += time.perf_counter() - t1
        drive = np.outer(u, INPUT_SCALING * w_in)  # (T, N), shared by the reservoir's harvests
        for sr in RADII:
            w = (w0 * (sr / rho)).tocsr()
            for a in LEAKS:
                t0 = time.perf_counter()
                states = np.empty((steps, n))
                xs = np.zeros(n)
                for k in range(steps):
                    xs = (1 - a) * xs + a * np.tanh(w @ xs + drive[k])
                    states[k] = xs
                t1 = time.perf_counter()
                m = states[train]
                mu, mu_y = m.mean(axis=0), y[train].mean(axis=0)
                mc = m - mu
                gram = mc.T @ mc
                rhs = mc.T @ (y[train] - mu_y)
                t2 = time.perf_counter()
                for beta in RIDGES:
                    w_out = scipy.linalg.cho_solve(
                        scipy.linalg.cho_factor(gram + beta * np.eye(n)), rhs)
                    pred = (states[test] - mu) @ w_out + mu_y
                    rows.append((sr, a, beta, nrmse(pred, y[test])))
                t3 = time.perf_counter()
                t["harvest"] += t1 - t0
                t["gram"] += t2 - t1
                t["solves"] += t3 - t2
    wall = time.perf_counter() - t_all
    df = pd.DataFrame(rows, columns=["spectral_radius", "leak_rate", "ridge", "nrmse"])
    best, cell = best_cell(df)
    return {"wall_s": wall, "stages": t, "best": best, "cell": cell}


def one_core(n: int, c: float) -> tuple[dict, dict]:
    """:func:`engine_stages` and :func:`numpy_loop` in a child process held to one core
    from its start (XLA:CPU runs independent operations of one program on several threads,
    measured at 1.65 cores busy for one engine process; a per-core figure must not)."""
    cmd = [sys.executable, __file__, "--one-core", str(n), str(c)]
    out = subprocess.run(cmd, capture_output=True, text=True,
                         preexec_fn=lambda: os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}))
    if out.returncode != 0:
        raise RuntimeError(f"the one-core stages failed: {out.stderr[-2000:]}")
    got = json.loads(out.stdout.strip().splitlines()[-1])
    got["loop"]["cell"] = tuple(got["loop"]["cell"])
    return got["stages"], got["loop"]


def _one_core_main(n: int, c: float) -> int:
    from esnsweep.runtime import config, studies

    with tempfile.TemporaryDirectory() as tmp:
        cfg = config.validate(config.compose(overrides(n, c, REPLICATES, Path(tmp))))
        data = studies.task_data(cfg)
        stages = engine_stages(n, c, Path(tmp))
        loop = numpy_loop(data, n, c)
    print(json.dumps({"stages": stages, "loop": loop}))
    return 0


def _peer_share(items):
    sys.path.insert(0, str(HERE.parent / "tests"))
    import resource

    from reservoirpy_peer import reservoirpy_nrmse

    t0 = time.perf_counter()
    out = [reservoirpy_nrmse(*a) for a in items]
    return out, time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def reservoirpy_rows(data, n: int, c: float) -> dict:
    """ReservoirPy's rate on the grid's rows (a sample, cycling its cells), a process per
    core, after one warm-up network per process."""
    from joblib import Parallel, delayed

    cores = os.cpu_count() or 1
    per = PEER_ROWS[n]
    cell_list = [(sr, a, b) for sr in RADII for a in LEAKS for b in RIDGES]

    def row(i):
        sr, a, b = cell_list[(7 * i) % len(cell_list)]
        return (data, n, a, sr, INPUT_SCALING, c, b, i)

    with Parallel(n_jobs=cores, backend="loky") as pool:
        pool(delayed(_peer_share)([row(10_000 + i)]) for i in range(cores))
        t0 = time.perf_counter()
        outs = pool(delayed(_peer_share)([row(j * per + k) for k in range(per)])
                    for j in range(cores))
        wall = time.perf_counter() - t0
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)
    done = sum(len(o[0]) for o in outs)
    return {"rows": done, "per_s": done / wall, "grid_s": ROWS / (done / wall),
            "median_nrmse": float(np.median([r for o in outs for r in o[0]])),
            "rss_mib": max(o[2] for o in outs) / 1024}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", choices=SIZES, default=None,
                    help="only these reservoir sizes")
    ap.add_argument("--no-peer", action="store_true", help="without ReservoirPy")
    ap.add_argument("--out", default=str(HERE / "out"))
    ap.add_argument("--one-core", nargs=2, metavar=("N", "C"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one_core:
        return _one_core_main(int(args.one_core[0]), float(args.one_core[1]))
    from esnsweep.runtime import config, studies

    t_all = time.perf_counter()
    records = []
    head = (f"{'N':>5}{'c':>6}{'matrix':>10}{'esnsweep s':>11}{'loop s':>8}{'rpy s':>8}"
            f"{'x loop':>8}{'x rpy':>7}{'RSS MiB':>8}   best median NRMSE (sr, leak, ridge)")
    print(head, flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for n, c in cells(args.sizes or SIZES):
            work = Path(tmp) / f"n{n}_c{c}"
            eng = engine_cli(n, c, work)
            cfg = config.validate(config.compose(overrides(n, c, REPLICATES, work / "x")))
            data = studies.task_data(cfg)  # ReservoirPy's series: the engine's, normalised
            stages, loop = one_core(n, c)
            rec = {"n_units": n, "connectivity": c, "engine": eng, "engine_stages": stages,
                   "loop": loop}
            if not args.no_peer:
                rec["reservoirpy"] = reservoirpy_rows(data, n, c)
            records.append(rec)
            print(_line(rec), flush=True)
    lines = [f"The field grid: NARMA10 (washout 200, train 3,000, test 800), {ROWS} rows per "
             f"cell ({len(RADII)} radii x {len(LEAKS)} leak rates x {len(RIDGES)} ridge values"
             f" x {REPLICATES} common reservoirs), input scaling {INPUT_SCALING}, float64, "
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
             "esnsweep: the command line on every core, warm compilation cache; loop: one "
             "core; rpy: ReservoirPy, a process per core, its 640-row time projected",
             head, *(_line(r) for r in records), "",
             "Stages, ms per harvest (5 ridge values each; one core): esnsweep's own "
             "functions / the loop's", _stage_head(), *(_stage_line(r) for r in records),
             "", f"memory_budget_mb {config.compose([])['memory_budget_mb']}; "
             f"benchmark wall {time.perf_counter() - t_all:.0f} s"]
    from field import save_run

    save_run(args.out, "field-grid", lines, records)
    return 0


STAGES = ("draw", "radius", "harvest", "gram", "solves")


def _line(r: dict) -> str:
    e, lp = r["engine"], r["loop"]
    kind = f"sparse {e['width']}" if e["matrix"] == "sparse" else "dense"
    text = (f"{r['n_units']:>5}{r['connectivity']:>6}{kind:>10}{e['wall_s']:>11.1f}"
            f"{lp['wall_s']:>8.1f}")
    peer = r.get("reservoirpy")
    text += f"{peer['grid_s']:>8.0f}" if peer else f"{'-':>8}"
    text += f"{lp['wall_s'] / e['wall_s']:>8.2f}"
    text += f"{peer['grid_s'] / e['wall_s']:>7.1f}" if peer else f"{'-':>7}"
    cells_text = (f"{e['best']:.3f} {e['cell']} / loop {lp['best']:.3f} {lp['cell']}")
    if peer:
        cells_text += f" / rpy all-rows median {peer['median_nrmse']:.3f}"
    return text + f"{e['rss_mib']:>8.0f}   {cells_text}"


def _stage_head() -> str:
    return f"{'N':>5}{'c':>6}" + "".join(f"{k:>16}" for k in STAGES) + f"{'program':>10}"


def _stage_line(r: dict) -> str:
    harvests = ROWS // len(RIDGES)
    e, lp = r["engine_stages"], r["loop"]["stages"]
    cols = "".join(f"{1e3 * e[k]:>8.1f}/{1e3 * lp[k] / harvests:<7.1f}" for k in STAGES)
    return f"{r['n_units']:>5}{r['connectivity']:>6}" + cols + f"{1e3 * e['program']:>10.1f}"


if __name__ == "__main__":
    sys.exit(main())
