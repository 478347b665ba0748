"""esnsweep: JAX-batched hyperparameter sweeps of echo state networks.

Public API: ``run(sweep, overrides)`` -> run or resume a sweep as the command line does and
return its rows; ``sweep(inputs=X, targets=Y, grid={...})`` -> sweep your own arrays (or a
file, or a benchmark source) and return the rows; ``evaluate(table, task=...)`` -> score a table of hyperparameter rows in one
batched job; ``load_results(path)`` -> pandas DataFrame of a results folder,
``rebuild(row)`` -> the exact network of a result row as NumPy arrays, ``free_run(net)`` ->
its free-run outputs; ``ConfigError``, what a user mistake raises.
The command lines are ``esnsweep`` (run a sweep) and ``esnsweep-report`` (render a report).
"""

import os
import sys

# OpenBLAS (the LAPACK behind jaxlib's QR/SVD on CPU) threading on the many small per-network
# factorisations costs more than it gains: measured 1.4x faster single-threaded on set 3.
# Set before numpy/jaxlib load it; a user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# XLA:CPU's multi-threaded Eigen splits reductions by thread count, which changes the last
# bits of results with the machine's core count; single-threaded programs are bit-identical
# everywhere and were no slower on these small per-network programs (both cores are used by
# worker processes instead). Only takes effect if jax has not initialised its backend yet.
# Every entry point (sweeps, demonstrations, rebuild) computes in float64: the study's
# numbers depend on it (docs/science/esn.md §1.3), and a module imported alone must not silently
# produce float32 results.
os.environ.setdefault("JAX_ENABLE_X64", "1")
_PIN = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
if "xla_cpu_multi_thread_eigen" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _PIN).strip()
# Compiled programs persist across processes (a rerun, a resume, each worker, a report skip
# most compile time) in cache_dir()/jax, for every module that compiles, whichever imports
# JAX first: JAX reads these variables when it is imported, and is told directly where it
# came before esnsweep. A user's own JAX_* wins; ESNSWEEP_COMPILATION_CACHE=0 turns it off.
# Every program is kept, however quick to compile: the closed loop and the report run many
# small operations outside jit, and loading each (a few ms) beats compiling it afresh in
# every process (20-40 ms; the on-line navigation test went from 24-29 s to 19 s).
if os.environ.get("ESNSWEEP_COMPILATION_CACHE", "1") != "0":
    from esnsweep.core.settings import cache_dir as _cache_dir  # noqa: E402 (imports no JAX)

    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_cache_dir() / "jax"))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    if "jax" in sys.modules:
        sys.modules["jax"].config.update("jax_compilation_cache_dir",
                                         os.environ["JAX_COMPILATION_CACHE_DIR"])
        sys.modules["jax"].config.update(
            "jax_persistent_cache_min_compile_time_secs",
            float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))

from esnsweep.runtime.checks import ConfigError as ConfigError  # noqa: E402
from esnsweep.runtime.store import load_results as load_results  # noqa: E402
from esnsweep.results import best as best, cells as cells  # noqa: E402

from esnsweep.version import __version__ as __version__  # noqa: E402


def free_run(net):
    """A rebuilt network's free-run outputs; see :func:`esnsweep.runtime.rebuilding.free_run`."""
    from esnsweep.runtime.rebuilding import free_run as _free_run

    return _free_run(net)


def rebuild(row):
    """The network of one result row; see :func:`esnsweep.runtime.rebuilding.rebuild`."""
    from esnsweep.runtime.rebuilding import rebuild as _rebuild

    return _rebuild(row)


def run(sweep=None, overrides=(), *, report=None):
    """Run or resume a sweep; see :func:`esnsweep.api.run`."""
    from esnsweep.api import run as _run

    return _run(sweep, overrides, report=report)


def sweep(inputs=None, targets=None, **options):
    """Sweep your own arrays (or a file, a benchmark source); see :func:`esnsweep.api.sweep`."""
    from esnsweep.api import sweep as _sweep

    return _sweep(inputs, targets, **options)


def evaluate(table, task="motor_primitives", esn=None, overrides=(), seed=0,
             pairing="independent"):
    """Score a table of hyperparameter rows; see :func:`esnsweep.api.evaluate`."""
    from esnsweep.api import evaluate as _evaluate

    return _evaluate(table, task, esn, overrides, seed, pairing)
