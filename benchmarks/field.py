"""Benchmark esnsweep where the field works: an input-driven task (NARMA10) at N = 100 .. 2,000
units and connectivity 0.1 and 0.01, against ReservoirPy on every core, in one run.

    python benchmarks/run.py --task narma10            # the table (about 15 minutes here)
    python benchmarks/run.py --task narma10 --quick    # fewer networks and sizes (~4 min)
    python benchmarks/field.py --cost-rule             # the dense/sparse loop cost only
    python benchmarks/field.py --radius                # the draw + spectral radius only

For each size and connectivity the engine runs a sweep of the task end to end exactly as
``esnsweep sweep=benchmarks/narma10 grid.n_units=[N] grid.connectivity=[c] ...`` does (every
core: its worker processes; grid, weights, spectral radius, teacher-forced run, ridge
readout, metrics, parquet), twice: the first run fills the compilation cache, the second is
timed end to end (process start-up, compile-cache reads, parquet included), and its
programs alone (``steady``: the workers' device calls after each one's first, from the run's
per-size timings). ReservoirPy 0.4
runs the same hyperparameters its natural way (``Reservoir(..., rc_connectivity=c, sr=...)``:
its sparse ``scipy.sparse`` matrix, rescaled by ARPACK's eigenvalue; ``>> Ridge``), one
network after another in a process per core (joblib), its imports and first network excluded.
Its networks are its own random draws, so the two are compared on their NRMSE distributions
(median), not network by network (``tests/test_reservoirpy.py`` checks those distributions
agree). Peak RSS is the largest process of each side.

The cost rule of ``esn.matrix=auto`` (``settings.SPARSE_COST``) comes from ``--cost-rule``:
the teacher-forced loop alone, dense against sparse rows, per padded size and width.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

import numpy as np  # noqa: E402

import esnsweep  # noqa: E402,F401  (sets OpenBLAS threading before numpy's first use)
from esnsweep.runtime import config, provenance, sweep  # noqa: E402

SIZES = (100, 200, 500, 1000, 2000)
CONNECTIVITIES = (0.1, 0.01)
# The hyperparameters every network shares (a good NARMA10 region).
FIXED = ["grid.spectral_radius=[0.9]", "grid.leak_rate=[1.0]", "grid.input_scaling=[0.5]",
         "grid.ridge=[1e-6]"]
# Networks per size for the engine (both cores) and for ReservoirPy (per core), full run.
# Whole micro-batches on both workers (of 8 at every size here), so no padding copies are
# timed, and at least two per worker, so the programs alone are timed after each first call;
# at N <= 200 enough for the workers' start-up to weigh as in a sweep of its size.
ENGINE_NETWORKS = {100: 1024, 200: 512, 500: 64, 1000: 32, 2000: 32}
ENGINE_LEAST = 32
PEER_NETWORKS = {100: 8, 200: 6, 500: 4, 1000: 2, 2000: 1}


def peak_rss_mib(who=resource.RUSAGE_SELF) -> float:
    return resource.getrusage(who).ru_maxrss / 1024


def engine_run(n_units: int, connectivity: float, networks: int, workdir: Path,
               matrix: str = "auto") -> dict:
    """One sweep of the task through the engine, run twice; the second timed."""
    overrides = ["sweep=benchmarks/narma10", f"grid.n_units=[{n_units}]",
                 f"grid.connectivity=[{connectivity}]", *FIXED,
                 f"grid.replicates={networks}", f"esn.matrix={matrix}",
                 f"output_dir={workdir / f'n{n_units}_c{connectivity}_{matrix}'}",
                 f"workers={os.cpu_count() or 1}",  # every core, as ReservoirPy's processes
                 "report=false", "progress=false", "overwrite=true"]
    cfg = config.validate(config.compose(overrides))
    sweep.run(cfg, log=lambda *_: None)  # fills the compilation cache
    t0 = time.perf_counter()
    summary = sweep.run(cfg, log=lambda *_: None)
    wall = time.perf_counter() - t0
    df = esnsweep.load_results(cfg.output_dir)
    # The programs alone: the workers' device calls after each one's first (which loads the
    # program), as ReservoirPy's rate below leaves out its imports and first network.
    timed, seconds = (sum(v[i] for v in summary["per_size"].values()) for i in (0, 1))
    return {"wall_s": wall, "networks": len(df), "per_s": len(df) / wall,
            "steady_per_s": timed / seconds if seconds > 0 else float("nan"),
            "median_nrmse": float(df["nrmse"].median()), "workers": summary.get("workers", 1),
            "matrix": str(df["reservoir_matrix"].iloc[0]),
            "width": int(df["sparse_row_width"].iloc[0]), "cfg": cfg}


def _reservoirpy_one(args) -> tuple[float, float]:
    """(seconds, test NRMSE) of one ReservoirPy network on the task's normalised series."""
    sys.path.insert(0, str(HERE.parent / "tests"))
    from reservoirpy_peer import reservoirpy_nrmse

    data, n_units, connectivity, seed = args
    t0 = time.perf_counter()
    nrmse = reservoirpy_nrmse(data, n_units, 1.0, 0.9, 0.5, connectivity, 1e-6, seed)
    return time.perf_counter() - t0, nrmse


def _reservoirpy_share(items) -> tuple[list, float, float]:
    """Runs in a pool process: its networks' NRMSEs, their seconds, and its peak RSS."""
    out = [_reservoirpy_one(a) for a in items]  # one BLAS thread: esnsweep sets it for the pool
    return [r for _, r in out], sum(t for t, _ in out), peak_rss_mib()


def reservoirpy_run(data, n_units: int, connectivity: float, per_core: int) -> dict:
    """ReservoirPy on every core: a process per core, ``per_core`` networks each, after one
    warm-up network per process (imports, first call)."""
    from joblib import Parallel, delayed

    cores = os.cpu_count() or 1
    with Parallel(n_jobs=cores, backend="loky") as pool:
        pool(delayed(_reservoirpy_share)([(data, n_units, connectivity, 10_000 + i)])
             for i in range(cores))
        t0 = time.perf_counter()
        outs = pool(delayed(_reservoirpy_share)(
            [(data, n_units, connectivity, j * per_core + k) for k in range(per_core)])
            for j in range(cores))
        wall = time.perf_counter() - t0
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)
    nrmse = [r for o in outs for r in o[0]]
    return {"wall_s": wall, "networks": len(nrmse), "per_s": len(nrmse) / wall,
            "median_nrmse": float(np.median(nrmse)), "rss_mib": max(o[2] for o in outs)}


def cost_rule(sizes=(128, 256, 512, 1024, 2048), connectivities=(0.1, 0.03, 0.01),
              steps: int = 400) -> list[str]:
    """The teacher-forced loop alone, ``x <- tanh(W x + b)`` over ``steps`` steps, vmapped
    over a micro-batch: seconds per network-step dense and with sparse rows, and the cost
    of a gathered entry in dense entries, ``G = (t_sparse / (n K)) / (t_dense / n^2)``:
    sparse pays where ``n > G K``."""
    import jax
    import jax.numpy as jnp

    from esnsweep.core import reservoir, settings

    def loop(w, b):
        def step(x, bt):
            x = jnp.tanh(reservoir.matvec(w, x) + bt)
            return x, x[0]
        return jax.lax.scan(step, jnp.zeros(b.shape[1]), b)[1]

    run = jax.jit(jax.vmap(loop, in_axes=(0, None)))
    lines = [f"{'n_pad':>6}{'c':>6}{'K':>6}{'dense us':>10}{'sparse us':>11}{'speed-up':>10}"
             f"{'G':>6}   (per network-step; micro-batches as the engine's)"]
    for n in sizes:
        for c in connectivities:
            width = settings.row_width(n, c)
            if width >= n:
                continue
            times = []
            for w_width in (0, width):
                b = settings.micro_batch(n, "cpu", row_width=w_width)
                keys = jax.random.split(jax.random.PRNGKey(0), b)
                w = jax.vmap(lambda k, ww=w_width: reservoir.draw_raw(k, n, c, n, ww)[0])(keys)
                drive = jnp.full((steps, n), 0.1)
                run(w, drive).block_until_ready()
                t0 = time.perf_counter()
                for _ in range(3):
                    run(w, drive).block_until_ready()
                times.append((time.perf_counter() - t0) / 3 / b / steps)
            g = (times[1] / (n * width)) / (times[0] / (n * n))
            lines.append(f"{n:>6}{c:>6}{width:>6}{times[0] * 1e6:>10.2f}{times[1] * 1e6:>11.2f}"
                         f"{times[0] / times[1]:>10.2f}{g:>6.1f}")
    return lines


def radius_check(sizes=(500, 1000, 2000), connectivities=CONNECTIVITIES, draws: int = 3,
                 micro: int = 8) -> list[str]:
    """The draw and spectral radius of the raw reservoir, each side's own way, against LAPACK
    (``numpy.linalg.eigvals`` of the dense matrix): ReservoirPy's ``spectral_radius`` (ARPACK
    ``eigs(k=1, which="LM")``) on its own sparse draws, and the engine's (restarted Arnoldi
    above 256 padded units, on the matrix as the engine stores it) on its draws, vmapped
    over a micro-batch (with its redraw check). Milliseconds per matrix and the largest
    relative error of the radius over
    ``draws`` matrices per size and connectivity."""
    import jax

    from esnsweep.core import reservoir, settings
    from reservoirpy import mat_gen
    from reservoirpy.mat_gen import spectral_radius

    esn_cfg = config.compose([])["esn"]  # the engine's default squarings and redraws
    lines = [f"{'N':>5}{'c':>6}{'rpy ms':>9}{'rpy max err':>13}{'esnsweep ms':>13}"
             f"{'esnsweep max err':>18}   (draw + radius per matrix; the radius's error "
             f"against LAPACK, {draws} draws)"]
    for n in sizes:
        n_pad = settings.padded_size(n)
        for c in connectivities:
            width = settings.matrix_width("auto", n, c)
            rpy_s, rpy_err = [], []
            for seed in range(draws):
                t0 = time.perf_counter()
                w = mat_gen.uniform(n, n, low=-1, high=1, connectivity=c, seed=seed)
                rho = spectral_radius(w)
                rpy_s.append(time.perf_counter() - t0)
                truth = np.abs(np.linalg.eigvals(w.toarray())).max()
                rpy_err.append(abs(rho - truth) / truth)
            keys = jax.random.split(jax.random.PRNGKey(n), micro)
            run = jax.jit(jax.vmap(lambda k, c=c, width=width: reservoir.draw_reservoir(
                k, n, c, n_pad, esn_cfg["spectral_squarings"], esn_cfg["max_redraws"],
                width)[:2]))
            jax.block_until_ready(run(keys))
            t0 = time.perf_counter()
            w0, rho = jax.block_until_ready(run(keys))
            eng_s = (time.perf_counter() - t0) / micro
            eng_err = []
            for i in range(draws):
                wi = reservoir.densify(jax.tree_util.tree_map(lambda a, i=i: a[i], w0), n_pad)
                truth = np.abs(np.linalg.eigvals(np.asarray(wi)[:n, :n])).max()
                eng_err.append(abs(float(rho[i]) - truth) / truth)
            lines.append(f"{n:>5}{c:>6}{1e3 * np.median(rpy_s):>9.1f}{max(rpy_err):>13.1e}"
                         f"{1e3 * eng_s:>13.1f}{max(eng_err):>18.1e}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="N = 100, 500, 2000 and a quarter of the networks")
    ap.add_argument("--cost-rule", action="store_true", help="only the loop's cost rule")
    ap.add_argument("--no-peer", action="store_true", help="the engine alone")
    ap.add_argument("--sizes", type=int, nargs="+", choices=SIZES, default=None,
                    help="only these reservoir sizes")
    ap.add_argument("--radius", action="store_true",
                    help="only each side's draw and spectral radius, against LAPACK")
    ap.add_argument("--out", default=str(HERE / "out"))
    args = ap.parse_args(argv)
    if args.cost_rule:
        print("\n".join(cost_rule()))
        return 0
    if args.radius:
        print("\n".join(radius_check()))
        return 0
    from esnsweep.runtime import studies

    sizes = args.sizes or ((100, 500, 2000) if args.quick else SIZES)
    scale = 4 if args.quick else 1
    cores = os.cpu_count() or 1
    t_all = time.perf_counter()
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            for c in CONNECTIVITIES:
                eng = engine_run(n, c, max(ENGINE_NETWORKS[n] // scale, ENGINE_LEAST),
                                 Path(tmp))
                rec = {"n_units": n, "connectivity": c, **{f"engine_{k}": v for k, v in
                                                           eng.items() if k != "cfg"}}
                if not args.no_peer:
                    data = studies.task_data(eng["cfg"])
                    peer = reservoirpy_run(data, n, c, max(PEER_NETWORKS[n] // scale, 1))
                    rec.update({f"reservoirpy_{k}": v for k, v in peer.items()})
                records.append(rec)
                print(_line(rec), flush=True)
        engine_rss = peak_rss_mib(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter() - t_all
    budget = config.compose([])["memory_budget_mb"]
    lines = [f"esnsweep on NARMA10 (4,000 steps: washout 200, train 3,000, test 800), ridge "
             f"readout, {platform.processor() or platform.machine()}, {cores} cores, float64",
             _head(), *(_line(r) for r in records), "",
             f"engine peak RSS {engine_rss:.0f} MiB (largest worker; memory_budget_mb "
             f"{budget}); benchmark wall {wall:.0f} s"]
    if not args.no_peer:
        lines.append(f"ReservoirPy peak RSS {max(r['reservoirpy_rss_mib'] for r in records):.0f}"
                     " MiB (largest pool process)")
        for label, keep in (("N <= 200", lambda r: r["n_units"] <= 200),
                            ("N = 1,000", lambda r: r["n_units"] == 1000)):
            for what, key in (("end to end", "engine_per_s"),
                              ("programs alone", "engine_steady_per_s")):
                ratios = [r[key] / r["reservoirpy_per_s"] for r in records if keep(r)]
                if ratios:
                    lines.append(f"  x ReservoirPy at {label}, {what}: {min(ratios):.1f} .. "
                                 f"{max(ratios):.1f}")
    save_run(args.out, f"field-{'quick' if args.quick else 'full'}", lines, records)
    return 0


def save_run(folder, name: str, lines: list[str], records: list[dict]) -> None:
    """Print a benchmark's table and keep it, with its records, the versions and the
    device, in ``folder/<name>-<time>.json``."""
    text = "\n".join(lines)
    print("\n" + text)
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    (out / f"{name}-{stamp}.json").write_text(json.dumps(
        {"text": text, "records": records, "versions": provenance.versions(),
         "device": provenance.device_info()}, indent=1, default=str))


def _head() -> str:
    return (f"{'N':>5}{'c':>6}{'matrix':>10}{'n':>5}{'esnsweep/s':>12}{'steady/s':>10}"
            f"{'NRMSE':>8}{'rpy n':>7}{'rpy/s':>9}{'NRMSE':>8}{'x rpy':>8}{'steady':>8}")


def _line(r: dict) -> str:
    kind = f"sparse {r['engine_width']}" if r["engine_matrix"] == "sparse" else "dense"
    text = (f"{r['n_units']:>5}{r['connectivity']:>6}{kind:>10}{r['engine_networks']:>5}"
            f"{r['engine_per_s']:>12.2f}{r['engine_steady_per_s']:>10.2f}"
            f"{r['engine_median_nrmse']:>8.3f}")
    if "reservoirpy_per_s" in r:
        text += (f"{r['reservoirpy_networks']:>7}{r['reservoirpy_per_s']:>9.2f}"
                 f"{r['reservoirpy_median_nrmse']:>8.3f}"
                 f"{r['engine_per_s'] / r['reservoirpy_per_s']:>8.1f}"
                 f"{r['engine_steady_per_s'] / r['reservoirpy_per_s']:>8.1f}")
    return text


if __name__ == "__main__":
    sys.exit(main())
