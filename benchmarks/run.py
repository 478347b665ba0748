"""Benchmark esnsweep on the motor-primitive study against NumPy and ReservoirPy baselines.

    python benchmarks/run.py --quick     # ~1-2 min: every set with 1 network per cell
    python benchmarks/run.py             # the full study: 11,340 + 30,800 + 19,600 networks
    python benchmarks/run.py --cold-cache      # ... compiling into an empty cache (a first run)
    python benchmarks/run.py --replicates 3    # 9,261 networks: the linear-scaling check

For each set the engine runs end to end exactly as ``esnsweep sweep=...`` does (grid, weights,
spectral scaling, simulation, readout, metrics, parquet parts), into a temporary folder. Then,
in the same process and on the same networks (rebuilt with ``esnsweep.rebuild``), a sample per
reservoir size runs through

- a plain NumPy loop, one network at a time (``tests/reference.py``: eigvals scaling, teacher
  forcing, pinv, free run), and
- ReservoirPy 0.4, one network at a time (``pip install -e '.[bench]'``), feedback emulated as
  input (Win = W_fb, u(n) = d(n-1)) during teacher forcing and with ``step`` in the free run,

and the script prints networks/s per size, the stage split, peak RSS, the speed-up ratios and
the agreement of the metrics. Figures also land in ``benchmarks/out/`` (JSON + parquet).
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
sys.path.insert(0, str(HERE.parent / "tests"))

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import reference  # noqa: E402

import esnsweep  # noqa: E402  (sets OpenBLAS threading before numpy loads)
from esnsweep.runtime import config, studies, sweep  # noqa: E402
from esnsweep.core import engine, esn, grid, settings

SETS = ("motor_primitives/set1", "motor_primitives/set2", "motor_primitives/set3")


def peak_rss_mib() -> float:
    """Peak RSS of this process or of the largest worker process, whichever is larger."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    workers = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, workers) / 1024


def time_weights(cfg) -> float:
    """Seconds to generate and spectrally scale every network's weights (batched, compiled)."""
    eng = engine.Engine(cfg, studies.task_data(cfg))
    table = grid.build(cfg.grid, cfg.seed)
    pads = table["n_units"].map(settings.padded_size).to_numpy()
    total = 0.0
    for n_pad in sorted(set(pads)):
        s = eng.settings(int(n_pad))
        b = eng.batch_size(int(n_pad))
        fn = jax.jit(jax.vmap(lambda p, s=s: esn.make_weights(p, s)))
        sub = table[pads == n_pad]
        jax.block_until_ready(fn(eng.params(sub.iloc[:b], b)))
        t0 = time.perf_counter()
        for i in range(0, len(sub), b):
            jax.block_until_ready(fn(eng.params(sub.iloc[i : i + b], b)))
        total += time.perf_counter() - t0
    return total


def numpy_baseline(net) -> dict:
    """One network in NumPy: scale by eigvals (as a NumPy user would), then train and score."""
    t0 = time.perf_counter()
    rho = np.abs(np.linalg.eigvals(net.W)).max()
    w = net.W * (net.row["spectral_radius"] / rho)
    net_np = type(net)(**{**net.__dict__, "W": w})
    out = reference.run(net_np, ridge=float(net.row["ridge"]))
    out["seconds"] = time.perf_counter() - t0
    return out


def reservoirpy_baseline(net) -> dict | None:
    try:
        from reservoirpy.nodes import Reservoir, Ridge
    except ImportError:
        return None
    w, s, t = net.washout, net.sampling, net.test
    t0 = time.perf_counter()
    n = net.W.shape[0]
    rho = np.abs(np.linalg.eigvals(net.W)).max()
    W = net.W * (net.row["spectral_radius"] / rho)
    res = Reservoir(W=W, Win=net.W_fb, bias=np.zeros(n), input_dim=net.W_fb.shape[1])
    forced = net.teacher[0 : w + s]  # u(n) = d(n-1) for n = 1..w+s
    states = res.run(forced)
    readout = Ridge(ridge=float(net.row["ridge"]), fit_bias=False)
    targets = net.teacher[w + 1 : w + s + 1]
    readout.fit(states[w:], targets)
    y = readout.run(states[-1:]).reshape(-1)
    ys = []
    for _ in range(t):
        y = readout.step(res.step(y)).reshape(-1)
        ys.append(y)
    seconds = time.perf_counter() - t0
    d_test = net.teacher[w + s + 1 : w + s + t + 1]
    fit = readout.run(states[w:])
    return {"seconds": seconds, "nrmse": reference.nrmse_sum(np.array(ys), d_test),
            "train_nrmse": reference.nrmse_sum(fit, targets)}


def run_set(name: str, replicates: int, sample: int, workdir: Path,
            pairing: str = "independent") -> dict:
    overrides = [f"sweep={name}", f"output_dir={workdir / name.replace('/', '_')}",
                 "report=false", "progress=false", "overwrite=true",
                 f"grid.replicates={replicates}", f"grid.pairing={pairing}"]
    cfg = config.validate(config.compose(overrides))
    summary = sweep.run(cfg, log=lambda *_: None)
    # Weights are timed in this one process; with N worker processes they ran N at a time.
    weights_s = time_weights(cfg) / summary.get("workers", 1)
    df = esnsweep.load_results(cfg.output_dir)
    rng = np.random.default_rng(0)
    rows = []
    for n_units, sub in df.groupby("n_units"):
        take = sub.iloc[rng.choice(len(sub), size=min(sample, len(sub)), replace=False)]
        for _, row in take.iterrows():
            net = esnsweep.rebuild(row)
            ref = numpy_baseline(net)
            rp = reservoirpy_baseline(net)
            tf_rel = abs(row["train_nrmse"] - ref["train_nrmse"]) / max(ref["train_nrmse"], 1e-300)
            ref_status = "ok" if np.isfinite(ref["nrmse"]) and ref["nrmse"] <= 1e30 else "diverged"
            rows.append({
                "set": name, "n_units": int(n_units), "network_id": int(row["network_id"]),
                "numpy_s": ref["seconds"], "reservoirpy_s": rp["seconds"] if rp else np.nan,
                "train_nrmse": row["train_nrmse"], "numpy_train_nrmse": ref["train_nrmse"],
                "reservoirpy_train_nrmse": rp["train_nrmse"] if rp else np.nan,
                "train_nrmse_abs_diff": abs(row["train_nrmse"] - ref["train_nrmse"]),
                "train_nrmse_rel_diff": tf_rel,
                "status": row["status"], "numpy_status": ref_status,
            })
    return {"name": name, "networks": len(df), "summary": summary, "weights_s": weights_s,
            "baseline": pd.DataFrame(rows)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 network per cell (about a minute)")
    ap.add_argument("--sample", type=int, default=None,
                    help="baseline networks per reservoir size (default 3 quick, 10 full)")
    ap.add_argument("--out", default=str(HERE / "out"))
    ap.add_argument("--replicates", type=int, default=None,
                    help="networks per grid cell (default 1 quick, 20 full = the study); "
                         "e.g. 3 for the 9,261-network run of the linear-scaling check")
    ap.add_argument("--pairing", choices=("independent", "common"), default="independent",
                    help="common = common random numbers (grid.pairing=common)")
    ap.add_argument("--cold-cache", action="store_true",
                    help="compile into an empty persistent cache (a user's first run)")
    args = ap.parse_args(argv)
    sample = args.sample or (3 if args.quick else 10)
    replicates = args.replicates or (1 if args.quick else 20)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        if args.cold_cache:  # the worker processes read it when they start
            os.environ["ESNSWEEP_CACHE_DIR"] = str(Path(tmp) / "cache")
        for name in SETS:
            results.append(run_set(name, replicates, sample, Path(tmp), args.pairing))
    wall_all = time.perf_counter() - t_all

    base = pd.concat([r["baseline"] for r in results], ignore_index=True)
    workers = results[0]["summary"].get("workers", 1)
    kind = "full study" if replicates == 20 else f"{replicates} per cell"
    lines = [f"esnsweep benchmark ({kind}) on "
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
             f"backend {jax.default_backend()}, float64, {workers} worker process(es), "
             f"{'empty' if args.cold_cache else 'warm'} compilation cache, pairing {args.pairing}",
             ""]
    lines.append(f"{'set':<24}{'networks':>9}{'wall s':>9}{'compile':>9}{'weights':>9}"
                 f"{'sim+ro':>9}{'write':>8}{'net/s':>9}")
    total_net, total_wall = 0, 0.0
    for r in results:
        s = r["summary"]
        sim = max(s["compute_s"] - r["weights_s"], 0.0)
        lines.append(f"{r['name']:<24}{r['networks']:>9,}{s['wall_time_s']:>9.1f}"
                     f"{s['compile_s']:>9.1f}{r['weights_s']:>9.1f}{sim:>9.1f}"
                     f"{s['write_s']:>8.2f}{r['networks'] / s['wall_time_s']:>9,.0f}")
        total_net += r["networks"]
        total_wall += s["wall_time_s"]
    lines.append(f"{'total':<24}{total_net:>9,}{total_wall:>9.1f}{'':>45}"
                 f"{total_net / total_wall:>9,.0f}")
    lines += ["", "(weights = generation + spectral scaling, timed separately on the same "
              "batches; sim+ro = compute - weights; compile = first call per bucket)", ""]

    per_size = {}
    for r in results:
        for k, (n, sec) in r["summary"]["per_size"].items():
            a = per_size.setdefault(int(k), [0, 0.0])
            a[0] += n
            a[1] += sec
    lines.append(f"{'N':>5}{'esnsweep net/s':>16}{'numpy net/s':>13}{'reservoirpy net/s':>19}"
                 f"{'x numpy':>9}{'x rpy':>8}")
    ratios = []
    for n in sorted(per_size):
        eng_rate = per_size[n][0] / per_size[n][1] if per_size[n][1] > 0 else np.nan
        b = base[base["n_units"] == n]
        np_rate = 1 / b["numpy_s"].mean() if len(b) else np.nan
        has_rp = len(b) and b["reservoirpy_s"].notna().any()
        rp_rate = 1 / b["reservoirpy_s"].mean() if has_rp else np.nan
        ratios.append({"n_units": n, "esnsweep_per_s": eng_rate, "numpy_per_s": np_rate,
                       "reservoirpy_per_s": rp_rate})
        lines.append(f"{n:>5}{eng_rate:>16,.0f}{np_rate:>13,.1f}{rp_rate:>19,.1f}"
                     f"{eng_rate / np_rate:>9.1f}{eng_rate / rp_rate:>8.1f}")
    # Whole-study baselines: per-size sample means weighted by each size's network count.
    counts = pd.Series({n: v[0] for n, v in per_size.items()})
    np_mean = base.groupby("n_units")["numpy_s"].mean().reindex(counts.index)
    rp_mean = base.groupby("n_units")["reservoirpy_s"].mean().reindex(counts.index)
    scale = total_net / counts.sum()
    np_study = float((np_mean * counts).sum() * scale)
    rp_study = float((rp_mean * counts).sum() * scale) if rp_mean.notna().all() else float("nan")
    lines += ["", f"whole run: esnsweep {total_wall:.1f} s; NumPy loop (estimated from the sample) "
              f"{np_study:.0f} s = {np_study / total_wall:.1f}x; ReservoirPy {rp_study:.0f} s = "
              f"{rp_study / total_wall:.1f}x", f"peak RSS {peak_rss_mib():.0f} MiB; "
              f"benchmark wall {wall_all:.0f} s"]
    same_status = (base["status"] == base["numpy_status"]).mean()
    tracked = base[base["status"] == "ok"]
    above = tracked[tracked["numpy_train_nrmse"] >= 1e-6]
    lines += ["", f"agreement on {len(base)} sampled networks: same status {same_status:.1%}; "
              "teacher-forced error |delta train_nrmse| median "
              f"{tracked['train_nrmse_abs_diff'].median():.1e}, "
              f"max {tracked['train_nrmse_abs_diff'].max():.1e}; relative <= 1e-6 for "
              f"{(tracked['train_nrmse_rel_diff'] <= 1e-6).mean():.1%} "
              f"({(above['train_nrmse_rel_diff'] <= 1e-6).mean():.1%} of the {len(above)} whose "
              f"error is above the float64 fitting floor, train_nrmse >= 1e-6)"]
    text = "\n".join(lines)
    print(text)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    tag = "quick" if args.quick else "full" if replicates == 20 else f"r{replicates}"
    tag += "-common" if args.pairing == "common" else ""
    base.to_parquet(out / f"baseline-{tag}-{stamp}.parquet")
    (out / f"summary-{tag}-{stamp}.json").write_text(json.dumps({
        "text": text, "sets": [{k: v for k, v in r.items() if k != "baseline"} for r in results],
        "per_size": ratios, "peak_rss_mib": peak_rss_mib(), "wall_s": wall_all,
        "numpy_study_s": np_study, "reservoirpy_study_s": rp_study,
        "versions": sweep.versions(), "device": sweep.device_info(),
    }, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
