"""Roofline of the motor-primitive study on this machine: per stage and reservoir size, what
the engine spends per network beside the best this machine does for that operation.

    python benchmarks/roofline.py              # padded sizes of the study (about 2 min)
    python benchmarks/roofline.py --sizes 20 100 --dtype float32
    python benchmarks/roofline.py --all-cores  # every other core runs the same meanwhile
    python benchmarks/roofline.py --all-cores --json out.json   # + the figures as JSON

Stages of ``esnsweep.core.esn.run_network`` (each jitted alone, vmapped over the engine's
micro-batch of that size, one core, exactly the engine's code):

    weights    draw W0, W_fb, spectral radius (Gelfand squarings + Ritz), scaling
    forcing    teacher-forced loop over washout + sampling (``harvest``)
    readout    QR of [M | T], SVD of R, pinv (``train_readout``)
    free run   the closed loop over the test window and the metrics

and the bound of each stage, the fastest of the measured micro-benchmarks at that shape:

    weights    PRNG: one bulk threefry draw of the two (N, N) uniform matrices (JAX) or
               NumPy's PCG64, whichever is faster; spectral radius: LAPACK ``geev``
               (``numpy.linalg.eigvals``) or the same number of batched (N, N) GEMMs,
               whichever is faster
    forcing    ``steps`` batched matrix-vector products ``x <- W x + c`` on a micro-batch of
               (N, N) matrices held in cache (a loop of nothing else), plus ``steps * N``
               tanh at the elementwise rate of a large array
    readout    LAPACK ``dgeqrf`` (``numpy.linalg.qr``, mode r) on (S, N + L) and
               ``dgesdd`` on (N, N), or JAX's batched versions, whichever is faster
    free run   as forcing over the test window, plus the W_fb W_out x products

and never above the engine's own time for that stage (it is one way this machine does it).
The study bound is the sum over its networks (counts per padded size from the grids) of
the per-stage bounds, divided by the cores; the engine's fraction is bound / engine time.
Measured on one core while the others idle, the bound overstates what the cores do together:
the QR and the loops share the L3 cache and memory bandwidth, and the engine runs one worker
per core. ``--all-cores`` measures engine and bound with every other core running the same
measurements meanwhile (one process each), the conditions of a sweep.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import esnsweep  # noqa: F401  (pins one thread per process before JAX loads)
import jax
import jax.numpy as jnp
import numpy as np

from esnsweep.core import engine, esn, grid, settings
from esnsweep.runtime import config, studies

SETS = ("motor_primitives/set1", "motor_primitives/set2", "motor_primitives/set3")


def timings(fn, repeats: int = 5) -> list[float]:
    """Seconds of ``repeats`` timed calls of ``fn`` (one warm-up call first)."""
    jax.block_until_ready(fn())
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        out.append(time.perf_counter() - t0)
    return out


def best_of(fn, repeats: int = 5) -> float:
    """Fastest of ``repeats`` timed calls of ``fn`` (one warm-up call first)."""
    return min(timings(fn, repeats))


def study_counts(seed: int = 0) -> dict[tuple[str, int], int]:
    """{(set, n_pad): networks} of the three motor-primitive grids."""
    out = {}
    for name in SETS:
        cfg = config.validate(config.compose([f"sweep={name}"]))
        table = grid.build(cfg.grid, cfg.seed)
        for n_pad, count in table["n_units"].map(settings.padded_size).value_counts().items():
            out[(name, int(n_pad))] = int(count)
    return out


class Stages:
    """The engine's stages for one bucket, each jitted alone over one micro-batch."""

    def __init__(self, cfg, n_pad: int, dtype: str, batches: int = 4):
        data = studies.task_data(cfg)
        esn_cfg = {**cfg.esn, "dtype": dtype}
        self.s = s = settings.settings_for(esn_cfg, data, n_pad, **grid.features(cfg.grid))
        self.micro = settings.micro_batch(n_pad)
        self.teacher = jnp.asarray(data.teacher)
        self.inputs = jnp.asarray(data.inputs)
        # The study's own networks of this padded size, a random sample of micro-batches
        # (a micro-batch runs the spectral radius's Gelfand fallback when one of its networks
        # needs it, so the draw matters).
        table = grid.build(cfg.grid, cfg.seed)
        mine = table["n_units"].map(settings.padded_size) == n_pad
        # A size no network of the study pads to: the set's networks at that many units.
        table = table[mine] if mine.any() else table.assign(n_units=n_pad)
        take = table.sample(n=min(len(table), batches * self.micro), random_state=0)
        eng = engine.Engine(cfg, data)
        self.batches = [eng.params(take.iloc[i : i + self.micro], self.micro)
                        for i in range(0, len(take), self.micro)]

        def forced(w, p):
            return esn.harvest(w, p, self.teacher, self.inputs, s)

        def readout(states, p):
            targets = self.teacher[s.washout + 1 : s.washout + s.sampling + 1]
            return esn.train_readout(states, targets, p.n_units, s, p.ridge)

        def free(w, p, w_out, x_last):
            ys, xs = esn.free_run(w, p, w_out, x_last, self.inputs, s)
            start = s.washout + s.sampling
            d = self.teacher[start + 1 : start + s.test + 1]
            return esn.metrics.free_run_metrics(ys[: s.scored], d[: s.scored], s.period)

        self.fns = {
            "weights": jax.jit(jax.vmap(lambda p: esn.make_weights(p, s))),
            "forcing": jax.jit(jax.vmap(forced)),
            "readout": jax.jit(jax.vmap(readout)),
            "free run": jax.jit(jax.vmap(free)),
            "whole": jax.jit(jax.vmap(
                lambda p: esn.run_network(p, self.teacher, self.inputs, s))),
        }

    def per_network(self) -> dict[str, float]:
        """Seconds per network of each stage (and of the whole ``run_network``), the mean
        over the sampled micro-batches."""
        f = self.fns
        total = dict.fromkeys([*f, "whole median"], 0.0)
        for p in self.batches:
            w = f["weights"](p)
            x_last, states = f["forcing"](w, p)
            w_out, _ = f["readout"](states, p)
            args = {"weights": (p,), "forcing": (w, p), "readout": (states, p),
                    "free run": (w, p, w_out, x_last), "whole": (p,)}
            for k in f:
                times = timings(lambda k=k: f[k](*args[k]), repeats=3)
                total[k] += min(times)
                if k == "whole":  # nearer what a sweep pays: it cannot pick its fastest calls
                    total["whole median"] += float(np.median(times))
        return {k: v / (self.micro * len(self.batches)) for k, v in total.items()}


def gemv_step(n_pad: int, micro: int, itemsize: int) -> float:
    """Seconds per network of one step ``x <- W x + c`` over a micro-batch of (n_pad, n_pad)
    matrices held in cache (XLA's batched dot, the fastest of the formulations tried:
    batch-minor elementwise sums and unrolled column sums were 1.5-5x slower here)."""
    dt = jnp.float32 if itemsize == 4 else jnp.float64
    rng = np.random.default_rng(0)
    w = jnp.asarray(rng.uniform(-1, 1, (micro, n_pad, n_pad)) / (2 * n_pad), dt)
    c = jnp.asarray(rng.uniform(-1, 1, (micro, n_pad)), dt)
    reps = 1000

    @jax.jit
    def loop(w, c):
        one = jax.vmap(lambda w, c: jax.lax.fori_loop(0, reps, lambda i, x: w @ x + c, c))
        return one(w, c)

    return best_of(lambda: loop(w, c)) / (reps * micro)


def tanh_rate(n_pad: int, itemsize: int) -> float:
    dt = jnp.float32 if itemsize == 4 else jnp.float64
    x = jnp.asarray(np.random.default_rng(0).normal(size=(4096, n_pad)), dt)
    fn = jax.jit(jnp.tanh)
    return x.size / best_of(lambda: fn(x))


def prng_bound(n_pad: int, micro: int) -> float:
    """Seconds per network for the two (n_pad, n_pad) uniform draws (mask, values)."""
    keys = jax.random.split(jax.random.PRNGKey(0), micro)
    draw = jax.jit(jax.vmap(lambda k: jax.random.uniform(k, (2, n_pad, n_pad), jnp.float64)))
    t_jax = best_of(lambda: draw(keys)) / micro
    gen = np.random.default_rng(0)
    t_np = best_of(lambda: gen.random((micro, 2, n_pad, n_pad))) / micro
    return min(t_jax, t_np)


def radius_bound(n_pad: int, micro: int, squarings: int) -> float:
    """Seconds per network for the spectral radius: geev, or the squarings as GEMMs."""
    rng = np.random.default_rng(0)
    a = rng.uniform(-1, 1, (micro, n_pad, n_pad))
    t_geev = best_of(lambda: [np.linalg.eigvals(m) for m in a]) / micro
    aj = jnp.asarray(a)

    @jax.jit
    def squares(b):
        return jax.lax.fori_loop(0, squarings, lambda i, b: b @ b * 1e-3, b)

    return min(t_geev, best_of(lambda: squares(aj)) / micro)


def readout_bound(n_pad: int, micro: int, samples: int, outputs: int) -> float:
    rng = np.random.default_rng(0)
    m = rng.normal(size=(micro, samples, n_pad + outputs))
    r = rng.normal(size=(micro, n_pad, n_pad))
    t_np = (best_of(lambda: [np.linalg.qr(x, mode="r") for x in m])
            + best_of(lambda: [np.linalg.svd(x) for x in r])) / micro
    mj, rj = jnp.asarray(m), jnp.asarray(r)
    qr = jax.jit(jax.vmap(lambda x: jnp.linalg.qr(x, mode="r")))
    svd = jax.jit(jax.vmap(lambda x: jnp.linalg.svd(x, full_matrices=False)))
    t_jax = (best_of(lambda: qr(mj)) + best_of(lambda: svd(rj))) / micro
    return min(t_np, t_jax)


def bounds(s: settings.Settings, micro: int, itemsize: int) -> dict[str, float]:
    n, L = s.n_pad, s.n_outputs
    th = tanh_rate(n, itemsize)
    forced = s.washout + s.sampling
    loop = gemv_step(n, micro, itemsize) + n / th  # one step: W x and N tanh
    # + W_out x and W_fb y: (L, n) and (n, L) products, charged at the same rate per entry
    free_step = loop + gemv_step(n, micro, itemsize) * 2 * n * L / (n * n)
    w = prng_bound(n, micro) + radius_bound(n, micro, esn.reservoir.RITZ_SQUARINGS)
    return {"weights": w, "forcing": forced * loop,
            "readout": readout_bound(n, micro, s.sampling, L),
            "free run": s.test * free_step}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=None,
                    help="padded sizes (default: those of the study)")
    ap.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    ap.add_argument("--all-cores", action="store_true",
                    help="measure with every other core running the same meanwhile")
    ap.add_argument("--json", default=None, metavar="PATH",
                    help="also write the per-size figures and the study's totals there")
    ap.add_argument("--as-load", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.as_load:  # one of --all-cores' other processes: the same work until stopped
        while True:
            for n_pad in args.sizes:
                cfg = config.validate(config.compose([f"sweep={SETS[2]}"]))
                st = Stages(cfg, n_pad, args.dtype)
                print("running", flush=True)
                st.per_network()
                bounds(st.s, st.micro, 4 if args.dtype == "float32" else 8)
    load = []
    counts = study_counts()
    cfg_by_set = {name: config.validate(config.compose([f"sweep={name}"])) for name in SETS}
    pads = sorted({n for _, n in counts}) if not args.sizes else sorted(args.sizes)
    itemsize = 4 if args.dtype == "float32" else 8
    cores = os.cpu_count() or 1
    if args.all_cores:
        import subprocess

        load = [subprocess.Popen(
            [sys.executable, __file__, "--as-load", "--dtype", args.dtype, "--sizes",
             *map(str, pads)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            for _ in range(cores - 1)]
        for proc in load:  # each has compiled and started its first measurement
            proc.stdout.readline()
    stages = ("weights", "forcing", "readout", "free run")
    busy = f"the other {cores - 1} busy with the same" if load else "the others idle"
    print(f"roofline on {os.cpu_count()} cores, backend {jax.default_backend()}, dynamics "
          f"{args.dtype}; ms per network on one core, {busy} (engine | bound)\n")
    print(f"{'N_pad':>6}{'micro':>6}" + "".join(f"{k:>18}" for k in stages)
          + f"{'sum':>16}{'whole':>8}{'frac':>6}")
    total_eng, total_bound, total_whole, total_median = 0.0, 0.0, 0.0, 0.0
    rows = []
    for n_pad in pads:
        users = [name for name, n in counts if n == n_pad] or [SETS[2]]
        cfg = cfg_by_set[users[-1]]
        st = Stages(cfg, n_pad, args.dtype)
        eng = st.per_network()
        # The engine's own stage is one way this machine does that operation: a
        # micro-benchmark slower than it (the LAPACK readout with the other core busy, say)
        # bounds nothing.
        bd = {k: min(v, eng[k]) for k, v in bounds(st.s, st.micro, itemsize).items()}
        e_sum = sum(eng[k] for k in stages)
        b_sum = sum(bd[k] for k in stages)
        row = f"{n_pad:>6}{st.micro:>6}"
        for k in stages:
            row += f"{eng[k] * 1e3:>10.3f} |{bd[k] * 1e3:>6.3f}"
        row += f"{e_sum * 1e3:>8.2f} |{b_sum * 1e3:>6.2f}{eng['whole'] * 1e3:>8.2f}"
        row += f"{b_sum / eng['whole']:>6.0%}"
        print(row, flush=True)
        nets = sum(c for (name, n), c in counts.items() if n == n_pad)
        rows.append({"n_pad": n_pad, "micro": st.micro, "networks": nets,
                     "engine_ms": {k: eng[k] * 1e3 for k in eng},
                     "bound_ms": {k: bd[k] * 1e3 for k in stages}})
        total_eng += nets * e_sum
        total_whole += nets * eng["whole"]
        total_median += nets * eng["whole median"]
        total_bound += nets * b_sum
    for proc in load:
        proc.kill()
    if not args.sizes:
        print(f"\nstudy (61,740 networks over {cores} cores): engine stages {total_eng / cores:.1f} s"
              f", whole run_network {total_whole / cores:.1f} s (median of its calls "
              f"{total_median / cores:.1f} s), bound {total_bound / cores:.1f} s"
              f"; the engine at {total_bound / total_whole:.0%} of the bound's speed")
    if args.json:
        totals = ({"cores": cores, "stages_s": total_eng / cores, "whole_s": total_whole / cores,
                   "whole_median_s": total_median / cores, "bound_s": total_bound / cores}
                  if not args.sizes else {})
        Path(args.json).write_text(json.dumps({
            "dtype": args.dtype, "all_cores": args.all_cores, "sizes": rows, **totals}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
