"""Benchmark esnsweep on the motor-primitive study against its peers, in one run.

    python benchmarks/run.py --quick     # ~5 min: every set with 1 network per cell
    python benchmarks/run.py             # the full study: 11,340 + 30,800 + 19,600 networks
    python benchmarks/run.py --cold-cache      # ... compiling into an empty cache (a first run)
    python benchmarks/run.py --replicates 3    # 9,261 networks: the linear-scaling check
    python benchmarks/run.py --peers numpy reservoirpy   # a subset of the peers
    python benchmarks/run.py --ridge           # + the engine with ORC's ridge readout
    python benchmarks/run.py --peers --bound   # no peers; the study as one command against
                                               # the both-cores bound (a full run does it too)
    python benchmarks/run.py --task narma10    # the field's regime instead: NARMA10 at
                                               # N = 100..2,000 (benchmarks/field.py)
    python benchmarks/run.py --task field-grid # the grid the field sweeps: ridge ladders,
                                               # common seeds (benchmarks/field_grid.py)

For each set the engine runs end to end exactly as ``esnsweep sweep=...`` does (grid, weights,
spectral scaling, simulation, readout, metrics, parquet parts), into a temporary folder. Then,
in the same process, on ``--sample`` networks per set and reservoir size (whole grid cells,
at least 50 networks: 3 cells of 20 in the study; rebuilt with ``esnsweep.rebuild``, so the same weights),
each peer of ``benchmarks/peers.py`` runs on every core (a joblib process per core, one
thread each): the NumPy loop, ReservoirPy, and OpenReservoirComputing as documented, jitted
by a careful user and vmapped per grid cell (``pip install -e '.[bench]'``). A peer's
whole-study time is its measured rate per set and size times that size's networks; the
table prints the sample size beside every rate. Agreement: each peer's teacher-forced NRMSE
against the NumPy oracle on the same weights (ORC with the same ridge readout). Figures also
land in ``benchmarks/out/`` (JSON + parquet). ``benchmarks/roofline.py`` prints the per-stage
bound of this machine; ``benchmarks/float32.py`` the float32 check of the box statistics.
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
import peers  # noqa: E402

import esnsweep  # noqa: E402  (sets OpenBLAS threading before numpy loads)
from esnsweep.runtime import config, provenance, studies, sweep  # noqa: E402
from esnsweep.core import engine, esn, grid, settings  # noqa: E402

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


# The like-for-like engine run (--ridge): ORC's readout, ridge on beta = peers.ORC_BETA.
RIDGE = ["esn.readout=ridge", f"grid.ridge=[{peers.ORC_BETA:g}]"]


def run_engine(name: str, replicates: int, workdir: Path, pairing: str,
               extra: list[str] = ()) -> dict:
    """One set through the engine, exactly as ``esnsweep sweep=NAME`` runs it."""
    tag = "_ridge" if extra else ""
    overrides = [f"sweep={name}", f"output_dir={workdir / name.replace('/', '_')}{tag}",
                 "report=false", "progress=false", "overwrite=true",
                 f"grid.replicates={replicates}", f"grid.pairing={pairing}", *extra]
    cfg = config.validate(config.compose(overrides))
    summary = sweep.run(cfg, log=lambda *_: None)
    return {"name": name, "cfg": cfg, "summary": summary}


def study_command(workdir: Path) -> dict:
    """The whole study as one command, as a user types it (``esnsweep -m sweep=set1,set2,set3``,
    warm compilation cache), in ``workdir``: its wall time and, from the runs its folders
    record, the engine's programs (each set's compute seconds, averaged over its workers),
    the first call per bucket (compile) and the writes; the rest of the wall time is the
    command's fixed costs (start-up, imports, tracing, job boundaries, the tail)."""
    import commands

    from esnsweep.runtime import store

    wall = commands.timed(["-m", "sweep=" + ",".join(SETS), "report=false", "overwrite=true",
                           "progress=false"], workdir)
    recorded = {"programs_s": "compute_s", "compile_s": "compile_s", "write_s": "write_s"}
    split = dict.fromkeys(recorded, 0.0)
    for name in SETS:
        runs = store.read_index(workdir / "results" / name)["runs"]
        (parent,) = [r for r in runs if "workers" in r]  # the command's own, over its workers
        for ours, theirs in recorded.items():
            split[ours] += float(parent[theirs])
    return {"wall_s": wall, **split}


def study_against_bound(workdir: Path, out: Path) -> tuple[list[str], dict]:
    """The study as one command, the both-cores bound (``roofline.py --all-cores``), the study
    again: a ratio from one run, where this VM's speed drifts by 10-20 % from minute to
    minute (the two study runs bracket the bound's measurement)."""
    import subprocess

    first = study_command(workdir)
    bound_json = out / "roofline-all-cores.json"
    subprocess.run([sys.executable, str(HERE / "roofline.py"), "--all-cores", "--json",
                    str(bound_json)], check=True, capture_output=True, text=True)
    bound = json.loads(bound_json.read_text())
    second = study_command(workdir)
    wall = (first["wall_s"] + second["wall_s"]) / 2
    programs = (first["programs_s"] + second["programs_s"]) / 2
    b = bound["bound_s"]
    lines = [
        "the whole study as one command (esnsweep -m sweep=set1,set2,set3, warm cache) against "
        "the both-cores bound (roofline.py --all-cores), one run:",
        f"  command wall {first['wall_s']:.1f} s before the bound's measurement, "
        f"{second['wall_s']:.1f} s after; bound {b:.1f} s "
        f"(the engine's programs timed alone there: {bound['whole_s']:.1f} s, the fastest of "
        f"three calls per micro-batch back to back; {bound.get('whole_median_s', float('nan')):.1f}"
        f" s, their median: a sweep cannot pick its fastest calls)",
        f"  study / bound = {wall / b:.2f}x (target 1.3x); in the command the programs took "
        f"{programs:.1f} s ({programs / b:.2f}x the bound: each set's compute averaged over "
        f"its workers) and the fixed costs {wall - programs:.1f} s (start-up, tracing "
        f"{(first['compile_s'] + second['compile_s']) / 2:.1f} s of first calls, writes "
        f"{(first['write_s'] + second['write_s']) / 2:.1f} s, job boundaries, the tail)",
    ]
    return lines, {"study_runs": [first, second], "bound": bound, "ratio": wall / b}


def run_peers(run: dict, sample: int, chosen: list[str]) -> dict:
    """The peers on a sample of the set's networks, and the engine's weights stage timed."""
    name, cfg, summary = run["name"], run["cfg"], run["summary"]
    # Weights are timed in this one process; with N worker processes they ran N at a time.
    weights_s = time_weights(cfg) / summary.get("workers", 1)
    df = esnsweep.load_results(cfg.output_dir)
    rng = np.random.default_rng(0)
    rows, timing = [], []
    for n_units, sub in df.groupby("n_units"):
        # Whole grid cells (all their replicates), enough for ``sample`` networks: the
        # vmapped ORC peer takes one cell per call, the others the same networks one by one.
        cells = sub.groupby(["spectral_radius", "connectivity", "feedback_range"]).indices
        keys = list(cells)
        per_cell = len(next(iter(cells.values())))
        pick = rng.choice(len(keys), size=min(len(keys), -(-sample // per_cell)), replace=False)
        groups = [[esnsweep.rebuild(sub.iloc[i]) for i in cells[keys[k]]] for k in pick]
        nets = [n for g in groups for n in g]
        results = {}
        for peer in chosen:
            out, wall = peers.run_pool(peer, groups)
            results[peer] = out
            timing.append({"set": name, "n_units": int(n_units), "peer": peer,
                           "networks": len(nets), "wall_s": wall})
        if any(p in ("orc-jit", "orc-vmap") for p in chosen):
            results["numpy-ridge"], _ = peers.run_pool("numpy-ridge", groups)
        for i, net in enumerate(nets):
            row = net.row
            rec = {"set": name, "n_units": int(n_units), "network_id": int(row["network_id"]),
                   "status": row["status"], "train_nrmse": row["train_nrmse"],
                   "nrmse": row["nrmse"]}
            for peer, out in results.items():
                rec[f"{peer}_train_nrmse"] = out[i]["train_nrmse"]
                rec[f"{peer}_nrmse"] = out[i]["nrmse"]
            rows.append(rec)
    return {"name": name, "networks": len(df), "summary": summary, "weights_s": weights_s,
            "baseline": pd.DataFrame(rows),
            "timing": pd.DataFrame(timing, columns=["set", "n_units", "peer", "networks", "wall_s"]),
            "counts": df["n_units"].value_counts().to_dict()}


def agreement_lines(base: pd.DataFrame) -> list[str]:
    """How closely each peer on the same weights reproduces the reference it should equal."""
    def rel(a, b):
        return (a - b).abs() / b.abs().clip(lower=1e-300)

    ok = base[base["status"] == "ok"]
    out = [f"agreement on {len(base)} sampled networks (teacher-forced NRMSE, relative "
           "difference; free runs are chaotic and are not compared one by one):"]
    pairs = [("esnsweep", "train_nrmse", "numpy", "numpy_train_nrmse", "pinv, same weights"),
             ("reservoirpy", "reservoirpy_train_nrmse", "numpy", "numpy_train_nrmse",
              "its Ridge(ridge=0) vs pinv, same weights"),
             ("orc-jit", "orc-jit_train_nrmse", "numpy-ridge", "numpy-ridge_train_nrmse",
              f"ridge beta={peers.ORC_BETA:g} both, same weights"),
             ("orc-vmap", "orc-vmap_train_nrmse", "numpy-ridge", "numpy-ridge_train_nrmse",
              f"ridge beta={peers.ORC_BETA:g} both, same weights")]
    for a, ca, b, cb, what in pairs:
        if ca in ok and cb in ok:
            r = rel(ok[ca], ok[cb])
            above = ok[cb] >= 1e-6
            out.append(f"  {a} vs {b} ({what}): median {r.median():.1e}, <= 1e-6 for "
                       f"{(r <= 1e-6).mean():.0%} ({(r[above] <= 1e-6).mean():.0%} of the "
                       f"{int(above.sum())} above the float64 fitting floor 1e-6)")
    if "orc-docs_train_nrmse" in ok:
        out.append("  orc-docs draws its own reservoirs (normal values, its own sparsity "
                   "pattern): median train NRMSE "
                   f"{ok['orc-docs_train_nrmse'].median():.2e} vs esnsweep's "
                   f"{ok['train_nrmse'].median():.2e} on the same hyperparameters")
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--task" in argv:  # the field's regime: benchmarks/field.py, with the other flags
        i = argv.index("--task")
        task = argv[i + 1] if i + 1 < len(argv) else ""
        if task not in ("narma10", "field-grid"):
            print(f"run.py: error: --task {task!r} is not a benchmark task; allowed: "
                  "narma10, field-grid", file=sys.stderr)
            return 2
        rest = argv[:i] + argv[i + 2 :]
        if task == "field-grid":
            import field_grid

            return field_grid.main(rest)
        import field

        return field.main(rest)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 network per cell (a few minutes)")
    ap.add_argument("--sample", type=int, default=None,
                    help="peer networks per reservoir size and set (default 8 quick, 50 full;"
                         " whole grid cells, so up to one cell more)")
    ap.add_argument("--peers", nargs="*", default=None,
                    help=f"peers to time (default: those installed of {' '.join(peers.TIMED)})")
    ap.add_argument("--out", default=str(HERE / "out"))
    ap.add_argument("--replicates", type=int, default=None,
                    help="networks per grid cell (default 1 quick, 20 full = the study); "
                         "e.g. 3 for the 9,261-network run of the linear-scaling check")
    ap.add_argument("--pairing", choices=("independent", "common"), default="independent",
                    help="common = common random numbers (grid.pairing=common)")
    ap.add_argument("--ridge", action="store_true",
                    help="also run the engine with ORC's ridge readout (like for like)")
    ap.add_argument("--cold-cache", action="store_true",
                    help="compile into an empty persistent cache (a user's first run)")
    ap.add_argument("--bound", action=argparse.BooleanOptionalAction, default=None,
                    help="the whole study as one command against the both-cores bound, in "
                         "this run (default: with the full study; about 7 minutes)")
    args = ap.parse_args(argv)
    sample = args.sample or (8 if args.quick else 50)
    replicates = args.replicates or (1 if args.quick else 20)
    chosen = args.peers if args.peers is not None else [
        p for p in peers.TIMED if peers.available(p)]
    missing = [p for p in peers.TIMED if p not in chosen]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        if args.cold_cache:  # the worker processes read it when they start
            os.environ["ESNSWEEP_CACHE_DIR"] = str(Path(tmp) / "cache")
        runs = [run_engine(name, replicates, Path(tmp), args.pairing) for name in SETS]
        ridge_runs = [run_engine(name, replicates, Path(tmp), args.pairing, RIDGE)
                      for name in SETS] if args.ridge else []
        # The engine's peak memory: this process and its (finished) worker processes, before
        # any peer or the weights timing runs here.
        engine_rss = peak_rss_mib()
        for run in runs:
            results.append(run_peers(run, sample, chosen))
    wall_all = time.perf_counter() - t_all

    base = pd.concat([r["baseline"] for r in results], ignore_index=True)
    timing = pd.concat([r["timing"] for r in results], ignore_index=True)
    workers = results[0]["summary"].get("workers", 1)
    cores = os.cpu_count() or 1
    kind = "full study" if replicates == 20 else f"{replicates} per cell"
    lines = [f"esnsweep benchmark ({kind}) on "
             f"{platform.processor() or platform.machine()}, {cores} cores, "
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

    # Per set and size: the engine's rate (its non-compiling calls) and each peer's, all on
    # every core; peers on ``networks`` sampled networks (whole cells) of that size.
    lines.append(f"peers on all {cores} cores (a process per core), networks/s, on n sampled "
                 "networks per set and size:")
    head = f"{'set':<6}{'N':>5}{'n':>5}{'esnsweep':>10}" + "".join(f"{p:>13}" for p in chosen)
    lines.append(head + "".join(f"{'x ' + p:>13}" for p in chosen))
    study = {p: 0.0 for p in chosen}
    ratios = []
    for r in results:
        per_size = r["summary"]["per_size"]
        for n_units, sub in r["timing"].groupby("n_units"):
            n_eng, sec = per_size[str(n_units)] if str(n_units) in per_size else per_size[n_units]
            eng_rate = n_eng / sec if sec > 0 else float("nan")
            rates = {row.peer: row.networks / row.wall_s for row in sub.itertuples()}
            networks = int(sub["networks"].iloc[0])
            count = int(r["counts"][n_units])
            for p in chosen:  # the whole set's networks of this size at the peer's rate
                study[p] += count / rates[p]
            ratios.append({"set": r["name"], "n_units": int(n_units), "sample": networks,
                           "esnsweep_per_s": eng_rate, **{f"{p}_per_s": rates[p] for p in chosen}})
            lines.append(f"{r['name'][-4:]:<6}{n_units:>5}{networks:>5}{eng_rate:>10,.0f}"
                         + "".join(f"{rates[p]:>13,.1f}" for p in chosen)
                         + "".join(f"{eng_rate / rates[p]:>13.1f}" for p in chosen))
    lines += ["", f"whole run: esnsweep {total_wall:.1f} s end to end (start-up, compile, "
              "parquet included)"]
    for p in chosen:
        lines.append(f"  {p:<12} {study[p]:>9,.0f} s for the same networks at its sampled "
                     f"rates = {study[p] / total_wall:.1f}x esnsweep")
    if missing:
        lines.append(f"  not installed / not chosen: {' '.join(missing)} "
                     "(pip install -e '.[bench]')")
    fastest = min(study, key=study.get) if study else None
    if fastest:
        lines.append(f"fastest peer: {fastest}, esnsweep {study[fastest] / total_wall:.1f}x "
                     "faster on the whole run")
    if ridge_runs:
        ridge_wall = sum(r["summary"]["wall_time_s"] for r in ridge_runs)
        lines.append(f"like for like (--ridge): esnsweep with {' '.join(RIDGE)} (the readout "
                     f"ORC solves; every peer scales W by its own eigvals) {ridge_wall:.1f} s "
                     "end to end")
        for p in chosen:
            lines.append(f"  {p:<12} {study[p] / ridge_wall:.1f}x slower than it")
        lines += ["", "like for like per set and size (esnsweep ridge networks/s, x = how "
                  "many times a peer's time):"]
        for r, rr in zip(results, ridge_runs):
            per_size = rr["summary"]["per_size"]
            for n_units, sub in r["timing"].groupby("n_units"):
                n_eng, sec = per_size.get(str(n_units), per_size.get(n_units, (0, 0.0)))
                rate = n_eng / sec if sec > 0 else float("nan")
                rates = {row.peer: row.networks / row.wall_s for row in sub.itertuples()}
                for rec in ratios:
                    if rec["set"] == r["name"] and rec["n_units"] == int(n_units):
                        rec["esnsweep_ridge_per_s"] = rate
                lines.append(f"  {r['name'][-4:]:<6}{n_units:>5}{rate:>10,.0f}" + "".join(
                    f"   x {p} {rate / rates[p]:.1f}" for p in chosen))
    lines += ["", f"esnsweep peak RSS {engine_rss:.0f} MiB (largest process of the three "
              f"runs); with the peers {peak_rss_mib():.0f} MiB; benchmark wall {wall_all:.0f} s",
              ""]
    lines += agreement_lines(base)
    against = {}
    if args.bound if args.bound is not None else (replicates == 20 and not args.quick):
        with tempfile.TemporaryDirectory() as tmp:
            more, against = study_against_bound(Path(tmp), out)
        lines += ["", *more]
    text = "\n".join(lines)
    print(text)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    tag = "quick" if args.quick else "full" if replicates == 20 else f"r{replicates}"
    tag += "-common" if args.pairing == "common" else ""
    base.to_parquet(out / f"baseline-{tag}-{stamp}.parquet")
    timing.to_parquet(out / f"peers-{tag}-{stamp}.parquet")
    (out / f"summary-{tag}-{stamp}.json").write_text(json.dumps({
        "text": text, "sets": [{k: v for k, v in r.items() if k not in ("baseline", "timing", "counts")}
                               for r in results],
        "per_size": ratios, "peak_rss_mib": engine_rss, "wall_s": wall_all,
        "study_s": study, "study_against_bound": against,
        "versions": provenance.versions(), "device": provenance.device_info(),
    }, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
