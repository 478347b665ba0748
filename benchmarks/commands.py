"""Wall time of the user's commands, end to end (process start, Hydra, workers, compile from
the warm cache, compute, parquet; no reports), each in a fresh folder:

    python benchmarks/commands.py               # the full study (61,740 networks)
    python benchmarks/commands.py --replicates 2  # 2 networks per cell (6,174): a quick look

1. the whole motor-primitive study as three separate commands
   (``esnsweep sweep=motor_primitives/setK``) vs one multirun
   (``esnsweep -m sweep=motor_primitives/set1,motor_primitives/set2,motor_primitives/set3``,
   one pool of workers and one start-up for all three);
2. set 2 through Hydra's basic launcher (one process with its local workers) vs
   ``hydra/launcher=submitit_local hydra.sweeper.shards=2`` (two submitit jobs on this machine).

A warm-up run with one network per cell fills the compilation cache first, so every timed
command finds its programs there. ``--repeats R`` runs each command R times (interleaved) and
reports the fastest. Figures land in ``benchmarks/out/commands-*.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SETS = ("motor_primitives/set1", "motor_primitives/set2", "motor_primitives/set3")
QUIET = ["report=false", "progress=false"]


def timed(args: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "esnsweep", *args], cwd=cwd, capture_output=True,
                       text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"failed: esnsweep {' '.join(args)}\n{r.stdout}\n{r.stderr}")
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=20, help="networks per cell (20 = study)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", default=str(HERE / "out"))
    args = ap.parse_args(argv)
    reps = [f"grid.replicates={args.replicates}"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        warm = tmp / "warm"
        warm.mkdir()
        timed(["-m", f"sweep={','.join(SETS)}", "grid.replicates=1", *QUIET], warm)
        cases = {
            "three commands": [[f"sweep={s}", *reps, *QUIET] for s in SETS],
            "one multirun": [["-m", f"sweep={','.join(SETS)}", *reps, *QUIET]],
            "set 2, basic": [["sweep=motor_primitives/set2", *reps, *QUIET]],
            "set 2, submitit_local x 2": [["-m", "sweep=motor_primitives/set2", *reps, *QUIET,
                                           "hydra/launcher=submitit_local",
                                           "hydra.sweeper.shards=2"]],
        }
        best: dict[str, float] = {}
        for rep in range(args.repeats):
            for name, commands in cases.items():
                cwd = tmp / f"{name.replace(' ', '_').replace(',', '')}-{rep}"
                cwd.mkdir()
                wall = sum(timed(c, cwd) for c in commands)
                best[name] = min(best.get(name, float("inf")), wall)
    networks = 3087 * args.replicates
    lines = [f"esnsweep commands, {os.cpu_count()} cores, grid.replicates={args.replicates} "
             f"({networks:,} networks in the study), warm compilation cache, best of "
             f"{args.repeats}", ""]
    for name, wall in best.items():
        lines.append(f"  {name:<28}{wall:>8.1f} s")
    ratio = best["one multirun"] / best["three commands"]
    lines += ["", f"one multirun / three commands: {ratio:.2f}"
              f"  (saves {best['three commands'] - best['one multirun']:.1f} s)",
              f"submitit_local x 2 / basic (set 2): "
              f"{best['set 2, submitit_local x 2'] / best['set 2, basic']:.2f}"]
    text = "\n".join(lines)
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"commands-r{args.replicates}-{time.strftime('%Y%m%d-%H%M%S')}.json").write_text(
        json.dumps({"text": text, "seconds": best, "replicates": args.replicates}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
