"""Static settings of a compiled bucket and the sizes derived from them (no JAX needed).

``Settings`` is everything that is the same for all networks of one compiled program; the
padding ladder, the bytes one network needs, the micro-batch size and the device-call shape
follow from it. Kept free of JAX so that a sweep's parent process can check a memory budget
and start its worker processes without importing JAX (about a second).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from esnsweep.core import grid
from esnsweep.core.taskdata import TEST, TRAIN, SequenceData, TaskData


def cache_dir() -> Path:
    """Where esnsweep keeps compiled programs and generated data (demonstration logs):
    ``$ESNSWEEP_CACHE_DIR`` or ``~/.cache/esnsweep``."""
    return Path(os.environ.get("ESNSWEEP_CACHE_DIR", os.path.expanduser("~/.cache/esnsweep")))


def default_backend() -> str:
    import jax

    return jax.default_backend()


@dataclasses.dataclass(frozen=True)
class Settings:
    """Everything that is the same for all networks of a compiled batch (static)."""

    n_pad: int
    n_outputs: int
    n_inputs: int
    washout: int
    sampling: int
    test: int
    readout: str = "pinv"  # "pinv" (MATLAB tolerance) or "ridge" (beta per network)
    # Whether any network of the sweep has state noise / a leak rate below 1 / an input bias
    # (the values are per network); without, those terms are not compiled in.
    noise: bool = False
    leaky: bool = False
    bias: bool = False
    output_activation: str = "identity"  # "identity" or "tanh"
    dtype: str = "float64"  # dynamics dtype; the readout is always solved in float64
    spectral_squarings: int = 32
    max_redraws: int = 100
    period: int = 30  # samples per loop for the phase-aligned error; 0 = none
    saturation_window: int = 100
    # Free-run steps scored by the headline metrics (the test window); ``test`` may be longer
    # (recovery segments). None = all of ``test``.
    score: int | None = None
    # Extra scored windows and recovery tests, absolute step indices (stop exclusive):
    windows: tuple = ()  # ((start, stop), ...)
    recoveries: tuple = ()  # ((evaluation_start, evaluation_stop), ...)
    # The free run starts from x = 0 (a separate test sequence) instead of the last state.
    reset_before_test: bool = False
    # False: no recurrent weights (W = 0), the "ESN without recurrences" of the navigation paper.
    recurrent: bool = True
    # "loop": the papers' teacher-forced training and free run (esn.run_network); "sequences":
    # an input-driven task over sequences (sequences.run_network; SequenceData), whose shapes
    # follow: S sequences of T steps, the train / test rows, the objective's.
    layout: str = "loop"
    objective: str = "regress"  # sequences: "regress" or "classify"
    n_sequences: int = 1
    seq_steps: int = 0
    n_train: int = 0  # train rows (classify: train sequences)
    n_test: int = 0
    n_classes: int = 0
    state_mode: str = "last"  # classify: the "last" or the "mean" state after the washout
    free_run: int = 0  # closed-loop steps from the end of training (one series), 0 = none
    valid_threshold: float = 0.4
    readout_bias: bool = False  # an unregularised intercept (centred regression)
    # Whether any network of the sweep has output feedback (W_fb != 0): the test part then
    # runs in closed loop on the trained readout.
    feedback: bool = True
    # The reservoir matrix: 0 = dense (n_pad, n_pad); K > 0 = sparse, K non-zeros per row
    # (reservoir.Sparse). A function of the network's size and connectivity (row_width).
    row_width: int = 0
    # A data task's (train, test) state rows as ((start, stop), (start, stop)) where each is
    # one consecutive run (a single series): sliced, not gathered (a gather of 3,000 rows
    # measured 6.4 ms per network at 224 units on one core); () = gathered by index.
    row_spans: tuple = ()
    # esn.ridge_select=validation: the last this many training rows score each ridge value
    # with a readout fitted on the others (sequences.validation_nrmse); 0 = off.
    validation_rows: int = 0

    @property
    def steps(self) -> int:
        return self.washout + self.sampling + self.test

    @property
    def scored(self) -> int:
        return self.test if self.score is None else self.score


# Reservoir sizes are padded up to the next rung, so a sweep over many sizes compiles a few
# programs instead of one per size; above the last rung, to a multiple of 64. Rungs are
# multiples of 4 (whole AVX2 float64 vectors) up to 64 and 8 wide up to 88, where the cost
# of a network grows fastest with its padded size: the loops go as N_pad^2, the readout's SVD
# and the spectral radius as N_pad^3. The earlier ladder (..., 24, 32, 40, 48, 64, 80, 100)
# padded set 3's 25, 50 and 87 units to 32, 64 and 100, 1.3-1.6x the work of 28, 52 and 88;
# a warm compilation cache makes the two extra programs cost about half a second each.
PAD_LADDER = (4, 8, 12, 16, 20, 24, 28, 32, 36, 40, 44, 48, 52, 56, 60, 64, 72, 80, 88, 100,
              112, 128, 160, 192, 224, 256)

# On CPU a micro-batch's reservoir matrices (the per-step working set) should stay well
# inside the per-core L2 (512 KiB here), leaving room for the states streamed beside them, and
# small reservoirs gain nothing beyond 64 networks. Measured on this machine (networks/s by
# micro-batch): N=12 16:2,026 32:3,187 64:3,034 128:2,397; N=40 8:464 16:668 32:593;
# N=64 4:266 8:333 16:273; N=100 4:115 8:161 16:140. On GPU a micro-batch fills the device.
CPU_CACHE_BYTES = 1 << 18
CPU_MICRO_BATCH_MAX = 64
GPU_MICRO_BATCH = 2048


MATRIX_FORMATS = ("auto", "dense", "sparse")
# The cost rule of esn.matrix=auto: sparse when n_pad >= SPARSE_COST * row_width, i.e. when
# reading K gathered non-zeros per row costs less than n_pad dense ones, from SPARSE_FROM
# padded units. Measured by ``benchmarks/field.py --cost-rule`` (the teacher-forced loop,
# 2-core x86 VM, XLA CPU, 2026-12-18): a gathered entry costs G = 5-7 dense ones at n_pad
# 512-1024 and 3-4 at 2048 (the dense matrix no longer fits in cache there), 10-20 at 128-256
# (where the dense matrix does). Sparse rows made the loop 1.6x (512, c = 0.03), 2.3x (512,
# 0.01), 3.6x (1024, 0.01), 9.3x (2048, 0.01) and 1.7x (2048, 0.1) faster; where this rule
# keeps dense they were slower (0.2-0.8x) or tied (1024 at 0.1: 1.1x). (Measured with rows
# 10-30 % wider than row_width gives now, so the rule errs towards dense.)
SPARSE_COST = 6.0
SPARSE_FROM = 512


# A sparse network overflows (some row has more non-zeros than its width; it then runs
# dense) with probability at most this.
OVERFLOW_ODDS = 1e-4


@functools.lru_cache(maxsize=4096)
def row_width(n_units: int, connectivity: float) -> int:
    """The fixed row width of a sparse reservoir: the smallest multiple of 4 (whole AVX2
    float64 vectors) ``K`` with ``n P(Binomial(n, c) > K) <= OVERFLOW_ODDS`` (a row's count
    of non-zeros is Binomial(n, c): so at most one network in 10,000 has a row beyond it),
    at most ``n`` rounded up so. E.g. n = 2,000: K = 48 at c = 0.01 (mean 20), 276 at 0.1."""
    from scipy.stats import binom

    n, c = int(n_units), float(connectivity)
    full = int(math.ceil(n / 4) * 4)
    if c >= 1.0:
        return full
    k = np.arange(0, full + 1, 4)
    tail = binom.sf(k, n, c) * n
    return int(min(k[np.argmax(tail <= OVERFLOW_ODDS)] if (tail <= OVERFLOW_ODDS).any()
                   else full, full))


def matrix_width(matrix: str, n_units: int, connectivity: float) -> int:
    """``Settings.row_width`` of a network under ``esn.matrix``: 0 (dense) or its sparse
    row width (``auto``: where the cost rule says sparse pays)."""
    if matrix == "dense":
        return 0
    n_pad = padded_size(n_units)
    # Below SPARSE_FROM auto is dense whatever the width: the width's binomial tail (and
    # scipy.stats, 1.5 s to import here) is then not needed.
    if matrix == "auto" and n_pad < SPARSE_FROM:
        return 0
    width = row_width(n_units, connectivity)
    if matrix == "sparse":
        return width
    return width if n_pad >= SPARSE_COST * width else 0


def buckets(table, matrix: str) -> list[tuple[int, int]]:
    """The compiled bucket ``(n_pad, row_width)`` of every network of ``table`` (its
    ``n_units`` and ``connectivity`` columns) under ``esn.matrix``."""
    codes, keys = bucket_codes(table, matrix)
    return [keys[i] for i in codes.tolist()]


def bucket_codes(table, matrix: str) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """:func:`buckets` as ``(codes, keys)``: network ``i`` is in bucket ``keys[codes[i]]``
    (each distinct size and connectivity judged once: a million rows in about 0.1 s)."""
    size_code, sizes = pd.factorize(table["n_units"].to_numpy())
    conn_code, conns = pd.factorize(table["connectivity"].to_numpy())
    k = max(len(conns), 1)
    pair_code, pairs = pd.factorize(size_code.astype(np.int64) * k + conn_code)
    per_pair = [(padded_size(int(sizes[p // k])),
                 matrix_width(matrix, int(sizes[p // k]), float(conns[p % k])))
                for p in pairs.tolist()]
    keys = sorted(set(per_pair))
    lookup = np.asarray([keys.index(b) for b in per_pair], dtype=np.int64)
    return lookup[pair_code], keys


def padded_size(n_units: int) -> int:
    for rung in PAD_LADDER:
        if n_units <= rung:
            return rung
    return int(math.ceil(n_units / 64) * 64)


def bytes_per_network(s: Settings) -> int:
    """Peak device bytes one network needs in a batch (states, drive, SVD workspace,
    weights)."""
    n, L = s.n_pad, max(s.n_outputs, 1)
    item = 8
    if s.layout == "sequences":
        rows = s.seq_steps * s.n_sequences
        states = rows * n * item * (2 if s.feedback else 1)  # the harvest (and closed loop)
        readout = (s.n_train + 1) * (n + 1 + L) * item * 3  # [1 | M | T], its QR, centred
        return states + readout + _weight_bytes(s) + s.n_test * L * item * 2
    states = s.sampling * n * item * 4  # states, float64 copy, [M | T] and its QR
    drive = s.steps * n * item  # the free run's (test, n) input drive, with a margin
    free = s.test * (n + L) * item * 2
    return states + drive + free + _weight_bytes(s) + (s.steps + 1) * L * item


def _weight_bytes(s: Settings) -> int:
    """W0, W and the spectral radius's temporaries (Gelfand's n^2 products, or Arnoldi's
    basis), W_fb and W_in."""
    n, L, item = s.n_pad, max(s.n_outputs, 1), 8
    from_draw = s.row_width * 12 * 3 if s.row_width else n * 6 * item
    krylov = 3 * 201 * item if n > 256 else 0
    return n * (from_draw + krylov + (L + s.n_inputs) * item * 6)


def settings_for(esn_cfg: dict, task, n_pad: int, noise: bool = False,
                 leaky: bool = False, bias: bool = False, feedback: bool = True,
                 row_width: int = 0) -> Settings:
    """Static settings of one bucket: phases, readout, scoring windows of the task, the
    dynamics' switches of the sweep (``esnsweep.core.grid.features``) and the matrix
    format (``row_width``, 0 = dense)."""
    if isinstance(task, SequenceData):
        return dataclasses.replace(
            _sequence_settings(esn_cfg, task, n_pad, noise, leaky, bias, feedback),
            row_width=row_width)
    washout, sampling, score = task.phases or (esn_cfg["washout"], esn_cfg["sampling"],
                                               esn_cfg["test"])
    return Settings(
        row_width=row_width,
        n_pad=n_pad,
        n_outputs=task.n_outputs,
        n_inputs=task.n_inputs,
        washout=washout,
        sampling=sampling,
        test=task.test_steps,
        readout=esn_cfg["readout"],
        noise=bool(noise),
        leaky=bool(leaky),
        bias=bool(bias),
        dtype=esn_cfg["dtype"],
        spectral_squarings=esn_cfg["spectral_squarings"],
        max_redraws=esn_cfg["max_redraws"],
        period=task.period,
        score=score,
        windows=tuple((a, b) for _, a, b in task.windows),
        recoveries=tuple((a, b) for _, _, a, b in task.recoveries),
        reset_before_test=task.reset_before_test,
        recurrent=bool(esn_cfg.get("recurrent", True)),
        output_activation=task.output_activation,
    )


def _sequence_settings(esn_cfg: dict, task: SequenceData, n_pad: int, noise: bool,
                       leaky: bool, bias: bool, feedback: bool) -> Settings:
    classify = task.objective == "classify"
    roles = task.sequence_roles() if classify else None
    n_train = int((roles == TRAIN).sum()) if classify else len(task.rows(TRAIN))
    n_test = int((roles == TEST).sum()) if classify else len(task.rows(TEST))
    spans = () if classify else tuple(_span(task.rows(r)) for r in (TRAIN, TEST))
    return Settings(
        n_pad=n_pad, n_outputs=task.n_classes if classify else task.n_outputs,
        n_inputs=task.n_inputs, washout=0, sampling=n_train, test=n_test,
        readout=esn_cfg["readout"], noise=bool(noise), leaky=bool(leaky), bias=bool(bias),
        dtype=esn_cfg["dtype"], spectral_squarings=esn_cfg["spectral_squarings"],
        max_redraws=esn_cfg["max_redraws"], period=0,
        recurrent=bool(esn_cfg.get("recurrent", True)), layout="sequences",
        objective=task.objective, n_sequences=task.n_sequences, seq_steps=task.steps,
        n_train=n_train, n_test=n_test, n_classes=task.n_classes, state_mode=task.state,
        free_run=task.free_run, valid_threshold=float(task.valid_threshold),
        readout_bias=bool(task.readout_bias), feedback=bool(feedback) and not classify,
        row_spans=spans if all(spans) else (),
        validation_rows=(validation_rows(n_train, esn_cfg.get("validation_fraction", 0.2))
                         if esn_cfg.get("ridge_select", "none") == "validation" else 0),
    )


def validation_rows(n_train: int, fraction: float) -> int:
    """Training rows held out to choose the ridge: ``round(fraction * n_train)``, at least 1
    and leaving at least 1 to fit on."""
    return int(min(max(round(fraction * n_train), 1), n_train - 1))


def _span(rows: np.ndarray) -> tuple[int, int] | tuple[()]:
    """``(start, stop)`` where ``rows`` are the consecutive integers start .. stop - 1."""
    if len(rows) and rows[-1] - rows[0] + 1 == len(rows) and np.all(np.diff(rows) == 1):
        return int(rows[0]), int(rows[-1]) + 1
    return ()


def micro_batch(n_pad: int, backend: str | None = None, fit: int | None = None,
                row_width: int = 0) -> int:
    """Networks per micro-batch.

    CPU: a function of the matrix's size only (cache-sized: n_pad^2 entries, or n_pad K
    sparse), fewer where the memory budget holds fewer (``fit``: large reservoirs over long
    series). GPU: up to ``GPU_MICRO_BATCH``
    networks, as many as fit the memory budget, so where the budget binds the last bits are
    reproducible for the same ``memory_budget_mb``. Always a power of two.
    """
    if (backend or default_backend()) == "cpu":
        matrix = n_pad * row_width * 12 if row_width else n_pad * n_pad * 8
        want = min(max(CPU_CACHE_BYTES // matrix, 8), CPU_MICRO_BATCH_MAX)
        if fit is not None:
            want = max(1, min(want, fit))
    else:
        want = GPU_MICRO_BATCH if fit is None else max(1, min(fit, GPU_MICRO_BATCH))
    # A power of two: the default chunk size (2048) is then whole micro-batches.
    return 1 << int(math.floor(math.log2(want)))


def batch_shape(s: Settings, memory_budget_bytes: float, fixed_batch: int | None,
                backend: str | None = None) -> tuple[int, int]:
    """``(micro, calls)``: networks per micro-batch (fixed per bucket) and micro-batches per
    device call (from ``fixed_batch``, the ``batch_size`` key, else 1). Raises MemoryError,
    naming the budget, if one micro-batch does not fit."""
    per = bytes_per_network(s)
    micro = micro_batch(s.n_pad, backend, fit=int(memory_budget_bytes // per),
                        row_width=s.row_width)
    fit = int(memory_budget_bytes // (per * micro))
    if fit < 1:
        raise MemoryError(
            f"memory_budget_mb={memory_budget_bytes / 2**20:g} is too small for one batch of "
            f"{micro} networks of {s.n_pad} units ({per * micro / 2**20:.1f} MiB needed); "
            "raise memory_budget_mb"
        )
    if fixed_batch is not None:
        return micro, max(1, min(-(-fixed_batch // micro), fit))
    return micro, 1


def check_budget(cfg, data: TaskData, backend: str | None = None) -> None:
    """Every reservoir size of ``cfg`` fits ``memory_budget_mb`` (MemoryError otherwise)."""
    # The largest reservoir needs the most memory per network (dense: the most of all).
    largest = int(grid.extent(cfg.grid, "n_units")[1])
    s = settings_for(cfg.esn, data, padded_size(largest), **grid.features(cfg.grid))
    batch_shape(s, cfg.memory_budget_mb * 2**20, cfg.batch_size, backend)
