"""A few-minute check of the engine on a GPU machine: the study in float64 and float32.

    pip install -e . 'jax[cuda12]' && python benchmarks/gpu_check.py [--replicates 20]

Runs the three motor-primitive sets (one process, device-memory-sized batches) in float64 and
in float32 dynamics (float64 readout), and prints wall time, networks/s, device memory peak
networks/s per reservoir size
and, for float32, how closely it matches float64 (same status, rank correlation of nrmse).
Last, set 1 again with another batch and chunk size: the rows must be bit-identical.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

import esnsweep  # noqa: F401  (process set-up before jax loads)
from esnsweep.runtime import config, sweep
from esnsweep.runtime.store import load_results

SETS = ("motor_primitives/set1", "motor_primitives/set2", "motor_primitives/set3")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=20)
    ap.add_argument("--memory-budget-mb", type=float, default=30_000)
    args = ap.parse_args(argv)
    dev = jax.devices()[0]
    print(f"backend {jax.default_backend()}, device {dev.device_kind}")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for dtype in ("float64", "float32"):
            for name in SETS:
                out = Path(tmp) / dtype / name.replace("/", "_")
                cfg = config.validate(config.compose([
                    f"sweep={name}", f"grid.replicates={args.replicates}", f"esn.dtype={dtype}",
                    f"output_dir={out}", "report=false", "progress=false", "workers=1",
                    f"memory_budget_mb={args.memory_budget_mb}"]))
                t0 = time.perf_counter()
                s = sweep.run(cfg, log=lambda *_: None)
                wall = time.perf_counter() - t0
                df = load_results(out)
                rows[(dtype, name)] = df
                stats = dev.memory_stats() or {}
                peak = stats.get("peak_bytes_in_use", float("nan")) / 2**20
                print(f"{dtype} {name}: {len(df):,} networks in {wall:.1f} s "
                      f"({len(df) / wall:,.0f} net/s; compile {s['compile_s']:.1f} s), "
                      f"device peak {peak:,.0f} MiB")
                sizes = sorted(s["per_size"].items(), key=lambda kv: int(kv[0]))
                print("  net/s per size (non-compiling calls): " + ", ".join(
                    f"N={n} {c / sec:,.0f}" for n, (c, sec) in sizes if sec > 0))
        name = SETS[0]
        out = Path(tmp) / "rerun"
        cfg = config.validate(config.compose([
            f"sweep={name}", f"grid.replicates={args.replicates}", f"output_dir={out}",
            "report=false", "progress=false", "workers=1", "batch_size=100000",
            "chunk_size=1000", f"memory_budget_mb={args.memory_budget_mb}"]))
        sweep.run(cfg, log=lambda *_: None)
        again = load_results(out).sort_values("network_id").reset_index(drop=True)
        first = rows[("float64", name)].sort_values("network_id").reset_index(drop=True)
        numeric = [c for c in first.columns if first[c].dtype.kind in "fi"]
        same = all(np.array_equal(first[c].to_numpy(), again[c].to_numpy(), equal_nan=True)
                   for c in numeric)
        print(f"{name} rerun with batch_size=100000 chunk_size=1000: bit-identical {same}")
        for name in SETS:
            a, b = rows[("float64", name)], rows[("float32", name)]
            same = (a["status"] == b["status"]).mean()
            ra = a["nrmse"].rank().to_numpy()
            rb = b["nrmse"].rank().to_numpy()
            rho = float(np.corrcoef(ra, rb)[0, 1])
            print(f"float32 vs float64 {name}: same status {same:.1%}, rank correlation {rho:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
