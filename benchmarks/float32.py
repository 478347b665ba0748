"""Do float32 dynamics change the study's findings? Box-plot statistics, float32 vs float64.

    python benchmarks/float32.py                 # the three motor-primitive sets (~4 min)
    python benchmarks/float32.py --replicates 5  # a quarter of the networks

Runs each set twice through the engine (``esn.dtype=float64``, the default, and
``esn.dtype=float32``: reservoir dynamics in float32, the readout always solved in
float64), then for every box of the study's figures -- each value of each swept axis, per
set -- compares the float32 median and quartiles of the NRMSE with a bootstrap 95 %
interval of the float64 statistic (``--boot`` resamples of the networks in that box).
Free runs are chaotic, so single networks are not expected to agree; the question is
whether the figures would. Prints the fraction of statistics inside their intervals, the
boxes outside, and the wall time of each precision.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

import esnsweep
from esnsweep.runtime import config, sweep

SETS = ("motor_primitives/set1", "motor_primitives/set2", "motor_primitives/set3")
AXES = ("spectral_radius", "connectivity", "feedback_range", "n_units")
STATS = {"q1": 0.25, "median": 0.5, "q3": 0.75}


def run(name: str, dtype: str, replicates: int | None, out: Path) -> tuple[pd.DataFrame, float]:
    overrides = [f"sweep={name}", f"output_dir={out / name.replace('/', '_')}_{dtype}",
                 "report=false", "progress=false", "overwrite=true", f"esn.dtype={dtype}"]
    if replicates:
        overrides.append(f"grid.replicates={replicates}")
    cfg = config.validate(config.compose(overrides))
    t0 = time.perf_counter()
    sweep.run(cfg, log=lambda *_: None)
    return esnsweep.load_results(cfg.output_dir), time.perf_counter() - t0


def boxes(df: pd.DataFrame):
    """(axis, value) -> the NRMSE of that box, for every axis swept over several values.
    Non-finite NRMSE (diverged networks) count as +inf, as in the figures' quantiles."""
    y = df["nrmse"].where(np.isfinite(df["nrmse"]), np.inf).to_numpy()
    for axis in AXES:
        if df[axis].nunique() > 1:
            for value, idx in df.groupby(axis).indices.items():
                yield axis, value, y[idx]


def compare(d64: pd.DataFrame, d32: pd.DataFrame, boot: int, rng) -> pd.DataFrame:
    d32 = d32.set_index("network_id").loc[d64["network_id"]].reset_index()
    rows = []
    for (axis, value, a), (_, _, b) in zip(boxes(d64), boxes(d32)):
        samples = rng.integers(0, len(a), (boot, len(a)))
        for stat, q in STATS.items():
            dist = np.quantile(a[samples], q, axis=1)
            lo, hi = np.quantile(dist, [0.025, 0.975])
            v64, v32 = np.quantile(a, q), np.quantile(b, q)
            rows.append({"axis": axis, "value": value, "stat": stat, "float64": v64,
                         "float32": v32, "low": lo, "high": hi,
                         "inside": bool(lo <= v32 <= hi)})
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=None,
                    help="networks per grid cell (default: the study's 20)")
    ap.add_argument("--boot", type=int, default=2000)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "out"))
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    tables, times, lines = [], {"float64": 0.0, "float32": 0.0}, []
    with tempfile.TemporaryDirectory() as tmp:
        for name in SETS:
            d64, t64 = run(name, "float64", args.replicates, Path(tmp))
            d32, t32 = run(name, "float32", args.replicates, Path(tmp))
            times["float64"] += t64
            times["float32"] += t32
            same = (d64.set_index("network_id")["status"]
                    == d32.set_index("network_id").loc[d64["network_id"], "status"]).mean()
            cmp = compare(d64, d32, args.boot, rng).assign(set=name)
            tables.append(cmp)
            lines.append(f"{name}: {len(d64):,} networks, float64 {t64:.1f} s, float32 "
                         f"{t32:.1f} s; same status {same:.1%}; {cmp['inside'].mean():.0%} of "
                         f"{len(cmp)} box statistics inside the float64 bootstrap 95 % interval")
            print(lines[-1], flush=True)
    allc = pd.concat(tables, ignore_index=True)
    lines.append(f"all sets: float32 {times['float32']:.1f} s vs float64 "
                 f"{times['float64']:.1f} s ({times['float64'] / times['float32']:.2f}x); "
                 f"{allc['inside'].sum()} of {len(allc)} statistics ({allc['inside'].mean():.0%}) "
                 "inside their float64 interval")
    print("\n" + lines[-1])
    outside = allc[~allc["inside"]]
    if len(outside):
        print("\noutside (set, axis, value, statistic: float64 [interval] float32):")
        for r in outside.itertuples():
            print(f"  {r.set} {r.axis}={r.value:g} {r.stat}: {r.float64:.3g} "
                  f"[{r.low:.3g}, {r.high:.3g}] {r.float32:.3g}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    allc.to_parquet(out / f"float32-{stamp}.parquet")
    (out / f"float32-{stamp}.txt").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
