"""A check of the engine on a GPU machine, one command of at most about 5 minutes: the motor
study in float64 and float32, the data task (NARMA10) dense and sparse at N = 500..2,000,
and bit-identical reruns with other batch and chunk sizes.

On a machine whose Python already holds JAX with its CUDA plugin, NumPy, pandas, pyarrow,
SciPy and matplotlib, and has no network, the project needs only its small pure-Python
wheels (hydra-core, omegaconf, antlr4-python3-runtime; PyYAML where missing), downloaded
beforehand with ``pip download 'hydra-core==1.3.*' -d wheels`` (it brings the other two):

    pip install --no-index --find-links wheels hydra-core
    pip install --no-deps --no-build-isolation -e .   # the installed setuptools builds it
    python benchmarks/gpu_check.py        # --quick: a smaller run (about a minute)

(``flatbuffers``, which lets the engine keep its traced programs between processes, may be
brought along the same way, ``pip download flatbuffers -d wheels``; without it each
process traces its programs again, with the same results.)

(with network access, ``pip install -e . 'jax[cuda12]'`` does the same). It prints, per
part: wall time, networks/s, networks/s per reservoir size, the device's memory peak; for
float32 how closely it matches float64 (same status, rank correlation of the NRMSE, median
relative difference); for each rerun whether every numeric column is bit-identical.
``--cpu`` runs the same code here on the CPU at toy sizes (a check of the script itself).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import esnsweep  # noqa: F401  (process set-up before jax loads)

SETS = ("motor_primitives/set1", "motor_primitives/set2", "motor_primitives/set3")
# The data task: (N, connectivity, networks) per part, and the matrix formats compared.
DATA = ((500, 0.01, 256), (1000, 0.01, 128), (2000, 0.01, 64), (2000, 0.1, 64))
QUICK_DATA = ((500, 0.01, 64), (2000, 0.01, 32))
CPU_DATA = ((300, 0.05, 8),)


def _sweep(overrides, out: Path, budget: float) -> tuple[dict, float, object]:
    import jax

    from esnsweep.runtime import config, sweep
    from esnsweep.runtime.store import load_results

    cfg = config.validate(config.compose([
        *overrides, f"output_dir={out}", "report=false", "progress=false", "workers=1",
        f"memory_budget_mb={budget}"]))
    t0 = time.perf_counter()
    summary = sweep.run(cfg, log=lambda *_: None)
    wall = time.perf_counter() - t0
    stats = jax.devices()[0].memory_stats() or {}
    summary["device_peak_mib"] = stats.get("peak_bytes_in_use", float("nan")) / 2**20
    rows = load_results(out).sort_values("network_id").reset_index(drop=True)
    return summary, wall, rows


def _rate_line(summary: dict) -> str:
    sizes = sorted(summary["per_size"].items(), key=lambda kv: int(kv[0]))
    return "  net/s per size (non-compiling calls): " + (", ".join(
        f"N={n} {c / sec:,.1f}" for n, (c, sec) in sizes if sec > 0) or "none timed")


def _identical(a, b) -> bool:
    numeric = [c for c in a.columns if a[c].dtype.kind in "fiub"]
    return all(np.array_equal(a[c].to_numpy(), b[c].to_numpy(), equal_nan=True)
               for c in numeric)


def _agreement(a, b, metric: str = "nrmse") -> str:
    same = (a["status"] == b["status"]).mean()
    rho = float(np.corrcoef(a[metric].rank().to_numpy(), b[metric].rank().to_numpy())[0, 1])
    ok = (a["status"] == "ok") & (b["status"] == "ok")
    rel = ((a[metric] - b[metric]).abs() / a[metric].abs())[ok]
    return (f"same status {same:.1%}, rank correlation {rho:.4f}, median relative "
            f"difference {float(rel.median()):.1e}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=None,
                    help="motor study networks per cell (default 20 = the study; 2 quick)")
    ap.add_argument("--quick", action="store_true", help="a smaller run (about a minute)")
    ap.add_argument("--cpu", action="store_true", help="toy sizes, to check the script here")
    ap.add_argument("--memory-budget-mb", type=float, default=30_000)
    args = ap.parse_args(argv)
    import jax

    dev = jax.devices()[0]
    print(f"backend {jax.default_backend()}, device {dev.device_kind}, jax {jax.__version__}",
          flush=True)
    replicates = args.replicates or (1 if args.cpu else 2 if args.quick else 20)
    data = CPU_DATA if args.cpu else QUICK_DATA if args.quick else DATA
    budget = 2048 if args.cpu else args.memory_budget_mb
    sets = SETS[:1] if args.cpu else SETS
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        study = {}
        for dtype in ("float64", "float32"):
            for name in sets:
                s, wall, rows = _sweep([f"sweep={name}", f"grid.replicates={replicates}",
                                        f"esn.dtype={dtype}"],
                                       tmp / dtype / name.replace("/", "_"), budget)
                study[(dtype, name)] = rows
                print(f"{dtype} {name}: {len(rows):,} networks in {wall:.1f} s "
                      f"({len(rows) / wall:,.0f} net/s; compile {s['compile_s']:.1f} s), "
                      f"device peak {s['device_peak_mib']:,.0f} MiB", flush=True)
                print(_rate_line(s), flush=True)
        for name in sets:
            print(f"float32 vs float64 {name}: "
                  f"{_agreement(study[('float64', name)], study[('float32', name)])}")
        _, _, again = _sweep([f"sweep={sets[0]}", f"grid.replicates={replicates}",
                              "batch_size=100000", "chunk_size=1000"], tmp / "rerun", budget)
        print(f"{sets[0]} rerun with batch_size=100000 chunk_size=1000: bit-identical "
              f"{_identical(study[('float64', sets[0])], again)}", flush=True)

        phases = (["task.train=400", "task.test=200", "task.length=801"] if args.cpu else [])
        for n, c, networks in data:
            base = ["sweep=benchmarks/narma10", f"grid.n_units=[{n}]",
                    f"grid.connectivity=[{c}]", "grid.spectral_radius=[0.9]",
                    "grid.leak_rate=[1.0]", "grid.input_scaling=[0.5]",
                    f"grid.replicates={networks}", *phases]
            runs = {}
            for matrix in ("dense", "sparse"):
                for dtype in ("float64", "float32"):
                    s, wall, rows = _sweep([*base, f"esn.matrix={matrix}", f"esn.dtype={dtype}"],
                                           tmp / f"narma_{n}_{c}_{matrix}_{dtype}", budget)
                    runs[(matrix, dtype)] = rows
                    print(f"NARMA10 N={n} c={c} {matrix} {dtype}: {len(rows)} networks in "
                          f"{wall:.1f} s ({len(rows) / wall:,.2f} net/s; compile "
                          f"{s['compile_s']:.1f} s), device peak "
                          f"{s['device_peak_mib']:,.0f} MiB", flush=True)
                    print(_rate_line(s), flush=True)
            print(f"  sparse vs dense (float64): "
                  f"{_agreement(runs[('dense', 'float64')], runs[('sparse', 'float64')])}")
            print(f"  float32 vs float64 (sparse): "
                  f"{_agreement(runs[('sparse', 'float64')], runs[('sparse', 'float32')])}")
            _, _, again = _sweep([*base, "esn.matrix=sparse", "batch_size=100000",
                                  "chunk_size=7"], tmp / f"narma_{n}_{c}_rerun", budget)
            print(f"  sparse rerun with batch_size=100000 chunk_size=7: bit-identical "
                  f"{_identical(runs[('sparse', 'float64')], again)}", flush=True)
    print(f"gpu_check wall {time.perf_counter() - t_all:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
