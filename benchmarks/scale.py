"""A scale rehearsal on one machine: a 6.2-million-network sweep (100x the motor study) as
1,000 shard jobs writing into one results folder, with the networks made as cheap as the
engine allows (4 units, 2 + 20 + 10 steps) so that the folder's bookkeeping, not the
numerics, is what is measured:

    python benchmarks/scale.py                       # 6,200,000 networks, 1,000 shards
    python benchmarks/scale.py --networks 62000 --shards 100 --burst 8   # a smoke run

The shard jobs run in this order:

1. the first 1 % and then the first 10 % of the jobs, each in one of ``--drivers`` long-lived
   processes (one per core) that run job after job (``shard=i/1000``, composed and run as
   the command would: config, grid, engine, folder scan, parts, index), so that 1,000
   interpreter start-ups do not swamp the figures (one start-up is measured on its own);
2. the rest the same way, except for 1 % of the jobs, each started as its own process and
   killed (SIGKILL) at a random moment of its run, and a burst of ``--burst`` jobs started
   as that many processes at once (64 concurrent writers);
3. the killed jobs' same commands again, then the whole sweep's command without a shard
   (it must find nothing to compute).

After 1 %, 10 % and 100 % of the jobs it prints the folder's part files, index files and
their entries, bytes, the time of a resume scan (what the unsharded command does first) and
of an index rebuild from the parts alone, and the time and peak memory of opening the
dataset (every column into pandas; and only ``network_id`` and ``nrmse``). Last it checks
that the folder holds every network exactly once, and times the report (box plots, heat
maps, the study's replays, the explorer) and ``esnsweep-best`` on the whole folder, each
with its peak RSS, in a process of its own. Writes ``benchmarks/out/scale.json``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# 31 spectral radii x 20 feedback ranges x replicates: 620 networks per replicate.
RADII = [round(0.4 + 0.02 * k, 2) for k in range(31)]
RANGES = [float(f"{10.0 ** (-15 + 15 * k / 19):.3g}") for k in range(20)]
CHEAP = ["esn.washout=2", "esn.sampling=20", "esn.test=10", "task.samples_per_loop=10",
         "grid.n_units=[4]", "grid.connectivity=[0.9]", "progress=false", "report=false",
         "workers=1", "chunk_size=2048"]


def overrides(networks: int, folder: Path) -> list[str]:
    replicates = networks // (len(RADII) * len(RANGES))
    return [*CHEAP, f"grid.spectral_radius=[{','.join(map(str, RADII))}]",
            f"grid.feedback_range=[{','.join(map(str, RANGES))}]",
            f"grid.replicates={replicates}", f"output_dir={folder}"]


def command(args: list[str]) -> list[str]:
    return [sys.executable, "-m", "esnsweep", *args]


# -- the long-lived drivers -----------------------------------------------------------------
def _driver(args: list[str], shards: list[int], count: int, out) -> None:
    """Run shard jobs one after another in this process: the command's own path (compose,
    validate, run) without a new interpreter per job. Puts (shard, seconds) on ``out``."""
    from esnsweep.runtime import config, sweep

    quiet = lambda *a, **k: None  # noqa: E731
    for i in shards:
        t0 = time.perf_counter()
        cfg = config.validate(config.compose([*args, f"shard={i}/{count}"]))
        sweep.run(cfg, argv=command([*args, f"shard={i}/{count}"]), log=quiet)
        out.put((i, time.perf_counter() - t0))


def run_drivers(args: list[str], shards: list[int], count: int, drivers: int) -> list[float]:
    """The jobs ``shards`` across ``drivers`` processes; the seconds of each job."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_driver, args=(args, shards[d::drivers], count, queue))
             for d in range(drivers)]
    for p in procs:
        p.start()
    seconds = {}
    while len(seconds) < len(shards):
        i, s = queue.get(timeout=3600)
        seconds[i] = s
    for p in procs:
        p.join()
        if p.exitcode != 0:
            raise SystemExit(f"a driver exited {p.exitcode}")
    return [seconds[i] for i in shards]


# -- measurements ---------------------------------------------------------------------------
def folder_figures(folder: Path) -> dict:
    from esnsweep.runtime import store

    record = store.record_dir(folder)
    parts = list(folder.glob("part-*.parquet"))
    index_files = list((record / store.INDEX_DIR).glob("*.json"))
    entries = sum(len(json.loads(p.read_text()).get("parts", {})) for p in index_files)
    return {"part_files": len(parts), "index_files": len(index_files), "index_entries": entries,
            "part_bytes": sum(p.stat().st_size for p in parts),
            "record_bytes": sum(p.stat().st_size for p in record.rglob("*") if p.is_file())}


def timed_scan(folder: Path, rebuild: bool) -> tuple[float, int]:
    """Seconds of the resume scan of the whole sweep (every part checked against its index
    entry) or, with ``rebuild``, of rebuilding the index from the parts alone (the index
    moved aside and put back afterwards). Returns (seconds, parts found valid)."""
    from esnsweep.runtime import store

    header = store.read_header(folder)
    index = store.record_dir(folder) / store.INDEX_DIR
    aside = index.with_name("index-aside")
    if rebuild:
        os.replace(index, aside)
        index.mkdir()
    try:
        s = store.ResultStore(folder, header["identity"], header)
        t0 = time.perf_counter()
        valid = s.scan(log=lambda *a: None)
        return time.perf_counter() - t0, len(valid)
    finally:
        if rebuild:
            shutil.rmtree(index)
            os.replace(aside, index)


# A child's peak RSS in MB: the high-water mark of its own memory (VmHWM). Not ru_maxrss,
# which Linux carries over from the forked parent (this process, GBs by the end) into it.
PEAK = """
def PEAK():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM")) / 1024
"""

OPEN = PEAK + """
import sys, time
t0 = time.perf_counter()
import esnsweep
cols = None if sys.argv[2] == "all" else sys.argv[2].split(",")
df = esnsweep.load_results(sys.argv[1], columns=cols)
print(len(df), len(df.columns), time.perf_counter() - t0, PEAK())
"""


def timed_open(folder: Path, columns: str) -> dict:
    r = subprocess.run([sys.executable, "-c", OPEN, str(folder), columns], capture_output=True,
                       text=True)
    if r.returncode != 0:  # e.g. killed for memory: that is the figure
        return {"rows": 0, "columns": 0, "seconds": float("nan"), "peak_rss_mb": float("nan"),
                "error": f"exit {r.returncode}: {r.stderr.strip()[-300:]}"}
    rows, cols, seconds, peak_mb = r.stdout.split()
    return {"rows": int(rows), "columns": int(cols), "seconds": float(seconds),
            "peak_rss_mb": float(peak_mb)}


READER = PEAK + """
import sys, time
t0 = time.perf_counter()
if sys.argv[2] == "report":
    from esnsweep.report import render
    render.render_report(sys.argv[1], sys.argv[3])
else:
    import contextlib, io
    from esnsweep.cli import best
    with contextlib.redirect_stdout(io.StringIO()):
        best.main([sys.argv[1]])
print(time.perf_counter() - t0, PEAK())
"""


def timed_reader(folder: Path, which: str, out: Path) -> dict:
    """The report's (``report``) or esnsweep-best's (``best``) wall time and peak RSS on the
    whole folder, each in a process of its own."""
    r = subprocess.run([sys.executable, "-c", READER, str(folder), which, str(out)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        return {"seconds": float("nan"), "peak_rss_mb": float("nan"),
                "error": f"exit {r.returncode}: {r.stderr.strip()[-300:]}"}
    seconds, peak_mb = r.stdout.split()[-2:]
    return {"seconds": float(seconds), "peak_rss_mb": float(peak_mb)}


def checkpoint(folder: Path, done: int, count: int, job_seconds: list[float]) -> dict:
    out = {"shards_done": done, **folder_figures(folder)}
    out["resume_scan_s"], out["resume_scan_parts"] = timed_scan(folder, rebuild=False)
    out["index_rebuild_s"], _ = timed_scan(folder, rebuild=True)
    out["open_all_columns"] = timed_open(folder, "all")
    out["open_two_columns"] = timed_open(folder, "network_id,nrmse")
    tail = job_seconds[-max(1, len(job_seconds) // 10):]
    out["job_s_last_tenth"] = sum(tail) / len(tail)
    a, b = out["open_all_columns"], out["open_two_columns"]
    print(f"{done:>5}/{count} shards | {out['part_files']:>6,} parts {out['index_files']:>5,} "
          f"index files {out['index_entries']:>6,} entries {out['part_bytes'] / 2**20:8.1f} MiB | "
          f"scan {out['resume_scan_s']:6.2f} s rebuild {out['index_rebuild_s']:6.2f} s | "
          f"open all {a['seconds']:6.1f} s {a['peak_rss_mb']:7.0f} MB, two columns "
          f"{b['seconds']:5.1f} s {b['peak_rss_mb']:6.0f} MB | job {out['job_s_last_tenth']:.2f} s",
          flush=True)
    return out


# -- the processes: killed jobs and the burst ---------------------------------------------------
def killed_jobs(args, shards, count, cwd, rng, longest: float) -> list[dict]:
    """Each job of ``shards`` as its own process, SIGKILLed after a random time within
    ``longest`` seconds (what one job's process takes: the kill lands in its start-up, its
    compute or a part's write)."""
    out = []
    for i in shards:
        delay = rng.uniform(0.1 * longest, 0.95 * longest)
        p = subprocess.Popen(command([*args, f"shard={i}/{count}"]), cwd=cwd,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            p.wait(timeout=delay)
            state = f"finished before its kill ({p.returncode})"
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGKILL)
            p.wait()
            state = "killed"
        out.append({"shard": i, "kill_after_s": round(delay, 2), "state": state})
    return out


def burst(args, shards, count, cwd) -> float:
    """``len(shards)`` jobs started at once, each its own process; seconds until all end."""
    t0 = time.perf_counter()
    procs = [subprocess.Popen(command([*args, f"shard={i}/{count}"]), cwd=cwd,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for i in shards]
    for i, p in zip(shards, procs):
        _, err = p.communicate(timeout=3600)
        if p.returncode != 0:
            raise SystemExit(f"burst job shard={i}/{count} exited {p.returncode}: {err[-500:]}")
    return time.perf_counter() - t0


def every_network_once(folder: Path, total: int) -> dict:
    import pyarrow.dataset as ds

    import numpy as np

    ids = ds.dataset(folder, format="parquet").to_table(columns=["network_id"])
    ids = ids.column("network_id").to_numpy()
    unique = len(np.unique(ids))
    return {"rows": int(len(ids)), "distinct": unique, "expected": total,
            "ok": bool(len(ids) == unique == total)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--networks", type=int, default=6_200_000)
    ap.add_argument("--shards", type=int, default=1000)
    ap.add_argument("--drivers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--burst", type=int, default=64)
    ap.add_argument("--killed", type=float, default=0.01, help="fraction of jobs killed")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", default=None, help="keep the results folder here")
    a = ap.parse_args(argv)
    if a.networks % (len(RADII) * len(RANGES)):
        ap.error(f"--networks={a.networks} is not a multiple of {len(RADII) * len(RANGES)} "
                 f"(31 radii x 20 feedback ranges)")
    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="esnsweep-scale-"))
    work.mkdir(parents=True, exist_ok=True)
    folder = work / "results"
    if folder.exists():
        ap.error(f"{folder} exists; give another --keep")
    args = overrides(a.networks, folder)
    n = a.shards
    rng = random.Random(a.seed)
    late = list(range(n // 10, n))
    killed = sorted(rng.sample(late, max(1, round(a.killed * n))))
    rest = [i for i in late if i not in killed]
    bursting, rest = rest[-a.burst:], rest[: -a.burst]
    print(f"{a.networks:,} networks in {n:,} shard jobs ({a.networks // n:,} each) into {folder}; "
          f"{a.drivers} driver processes, {len(killed)} jobs killed, a burst of {len(bursting)}",
          flush=True)
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    r = subprocess.run(command([*args, "shard=0/1", "dry_run=true"]), cwd=work,
                       capture_output=True, text=True)
    startup_s = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(r.stderr)
    report: dict = {"networks": a.networks, "shards": n, "drivers": a.drivers,
                    "dry_run_process_s": startup_s, "checkpoints": []}
    seconds: list[float] = []
    for upto in sorted({max(1, n // 100), n // 10}):
        todo = list(range(len(seconds), upto))
        t0 = time.perf_counter()
        seconds += run_drivers(args, todo, n, a.drivers)
        print(f"  {len(todo)} jobs in {time.perf_counter() - t0:.1f} s", flush=True)
        report["checkpoints"].append(checkpoint(folder, upto, n, seconds))
    t0 = time.perf_counter()
    seconds += run_drivers(args, rest[:-1], n, a.drivers)
    report["drivers_rest_s"] = time.perf_counter() - t0
    print(f"  {len(rest) - 1} jobs in {report['drivers_rest_s']:.1f} s", flush=True)
    one = rest.pop()  # one job as its own process: how long a job's process takes
    t0 = time.perf_counter()
    subprocess.run(command([*args, f"shard={one}/{n}"]), cwd=work, check=True,
                   capture_output=True)
    report["one_job_process_s"] = time.perf_counter() - t0
    print(f"  one job as its own process: {report['one_job_process_s']:.1f} s", flush=True)
    report["killed"] = killed_jobs(args, killed, n, work, rng, report["one_job_process_s"])
    print(f"  {sum(k['state'] == 'killed' for k in report['killed'])} of {len(killed)} jobs "
          f"killed", flush=True)
    report["burst_s"] = burst(args, bursting, n, work)
    print(f"  a burst of {len(bursting)} concurrent jobs: {report['burst_s']:.1f} s", flush=True)
    report["killed_rerun_s"] = burst(args, killed, n, work)
    print(f"  the killed jobs' commands again: {report['killed_rerun_s']:.1f} s", flush=True)
    t0 = time.perf_counter()
    r = subprocess.run(command(args), cwd=work, capture_output=True, text=True)
    report["unsharded_rerun_s"] = time.perf_counter() - t0
    report["unsharded_rerun_says"] = (r.stdout + r.stderr).strip().splitlines()[-1:]
    print(f"  the unsharded command afterwards: {report['unsharded_rerun_s']:.1f} s "
          f"({report['unsharded_rerun_says']})", flush=True)
    report["checkpoints"].append(checkpoint(folder, n, n, seconds))
    report["every_network_once"] = every_network_once(folder, a.networks)
    for which in ("report", "best"):
        report[f"{which}_whole_folder"] = r = timed_reader(folder, which, work / "report")
        print(f"  {'the report' if which == 'report' else 'esnsweep-best'} of the whole "
              f"folder: {r['seconds']:.1f} s, peak RSS {r['peak_rss_mb']:.0f} MB", flush=True)
    report["total_s"] = time.perf_counter() - t_all
    report["peak_rss_mb_this_process"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"every network once: {report['every_network_once']}; {report['total_s'] / 60:.1f} min "
          f"in all", flush=True)
    out = HERE / "out"
    out.mkdir(exist_ok=True)
    (out / "scale.json").write_text(json.dumps(report, indent=1))
    if not a.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if report["every_network_once"]["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
