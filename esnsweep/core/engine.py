"""Batched execution: the one ``jit``/``vmap`` boundary around ``esn.run_network``.

Networks are grouped in buckets of padded size (``settings.padded_size``) and matrix format
(``settings.matrix_width``: dense, or sparse rows of a width), so one compiled program
serves every reservoir size that pads to the same bucket. A sparse network one of whose rows
has more non-zeros than its width (at most one network in 10,000, ``OVERFLOW_ODDS``) is run
again dense, so every row is exact. Within a bucket they run in *micro-batches* of a fixed
size that depends only on the bucket and the backend (``settings.micro_batch``): XLA's
code for a vmapped program (its fusion and the order of its reductions) changes with the
batch size, so a network's last bits would otherwise depend on how many networks run beside
it. A device call is ``lax.map`` over ``k`` micro-batches (``k`` from ``batch_size``, else
1), which leaves every micro-batch's code unchanged. The last call of a bucket
is filled up with copies of its first network and the copies are dropped. So a network's
result depends only on its own parameters, key and padded size -- not on the batch size,
its position, the chunking, the order or the shard (tested bit for bit).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import threading
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from jax import export

from esnsweep.core import esn, grid, reservoir, rows, sequences
from esnsweep.core.settings import batch_shape, buckets, cache_dir, settings_for
from esnsweep.core.taskdata import SequenceData, TaskData

jax.config.update("jax_enable_x64", True)
# Pinned: the per-row 1-D draws of reservoir.uniform_rows rely on partitionable threefry.
jax.config.update("jax_threefry_partitionable", True)
# The persistent compilation cache is set up by esnsweep/__init__.py.


@dataclasses.dataclass
class Timings:
    """Seconds spent in the first call per bucket (compile + run) and in later calls."""

    compile_s: float = 0.0
    compute_s: float = 0.0
    networks: int = 0
    # n_units -> [networks, seconds] over the non-compiling calls
    per_size: dict = dataclasses.field(default_factory=dict)


KEY_BLOCK = 4096


@jax.jit
def _fold_streams(root, streams):
    return jax.vmap(lambda s: jax.random.key_data(jax.random.fold_in(root, s)))(streams)


def network_keys(seed: int, pairing: str, streams) -> np.ndarray:
    """Key data (n, 2) uint32: fold_in(fold_in(PRNGKey(seed), pairing_code), stream).

    Streams go through one compiled program in blocks of ``KEY_BLOCK`` (a new length per
    chunk would otherwise compile a new program every time)."""
    root = jax.random.fold_in(jax.random.PRNGKey(seed), grid.PAIRING_CODES[pairing])
    streams = np.asarray(streams, dtype=np.uint32)
    n = len(streams)
    padded = np.zeros(-(-max(n, 1) // KEY_BLOCK) * KEY_BLOCK, dtype=np.uint32)
    padded[:n] = streams
    blocks = [np.asarray(_fold_streams(root, padded[i : i + KEY_BLOCK]))
              for i in range(0, len(padded), KEY_BLOCK)]
    return np.concatenate(blocks)[:n]


def network_function(s: esn.Settings, slots: int = 0):
    """``f(params, shared, recorded)`` of one network for a bucket's layout: the papers'
    loop (:func:`esnsweep.core.esn.run_network`, ``shared = (teacher, inputs)``) or an
    input-driven task over sequences (:func:`esnsweep.core.sequences.run_network`). With
    ``slots`` (a ridge ladder of that many values, :func:`ladder_groups`) it is ``f(params,
    ridges, count, shared, recorded)``, the ``run_ladder`` of the layout."""
    if slots:
        if s.layout == "sequences":
            return lambda p, g, c, sh, r=None: sequences.run_ladder(p, g, c, sh, s, r)
        return lambda p, g, c, sh, r=None: esn.run_ladder(p, g, c, sh[0], sh[1], s, r)
    if s.layout == "sequences":
        return lambda p, sh, r=None: sequences.run_network(p, sh, s, r)
    return lambda p, sh, r=None: esn.run_network(p, sh[0], sh[1], s, r)


# The columns whose values a harvest depends on: rows equal in all of them (and so in their
# random stream) differ only in their ridge, and share one harvest and normal equations.
HARVEST_COLUMNS = ("rng_stream",) + tuple(a for a in grid.AXES if a != "ridge")


def harvest_codes(rows: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Per row, ``(code, rank)``: the number of its class of rows equal in
    :data:`HARVEST_COLUMNS` (one network's ridge values), in order of first appearance, and
    its place in that class."""
    by = rows[list(HARVEST_COLUMNS)].reset_index(drop=True).groupby(list(HARVEST_COLUMNS),
                                                                    sort=False)
    return by.ngroup().to_numpy(), by.cumcount().to_numpy()


def ladder_groups(rows: pd.DataFrame, slots: int):
    """The harvests of ``rows`` (n): ``(first, ridges, counts, group, slot)``. Rows equal in
    :data:`HARVEST_COLUMNS` form a harvest of at most ``slots`` ridge values (more are split
    in order); ``first`` (G,) the position of each harvest's first row, ``ridges`` (G,
    slots) its values (unused slots repeat the first), ``counts`` (G,) how many it has, and
    per row its harvest ``group`` and ``slot``: its result is ``out[group, slot]``."""
    code, rank = harvest_codes(rows)
    split = pd.DataFrame({"c": code, "k": rank // slots})
    group = split.groupby(["c", "k"], sort=False).ngroup().to_numpy()
    slot = rank % slots
    _, first = np.unique(group, return_index=True)
    values = rows["ridge"].to_numpy(np.float64)
    ridges = np.repeat(values[first][:, None], slots, axis=1)
    ridges[group, slot] = values
    return first, ridges, np.bincount(group).astype(np.int32), group, slot


def ridge_chosen(rows: pd.DataFrame) -> np.ndarray:
    """Per row, whether its ridge value has the least ``validation_nrmse`` of its harvest's
    values (rows equal in :data:`HARVEST_COLUMNS`: one network's ridge ladder; the first of
    equals; none where no value validated finitely). A harvest's rows are never split
    between calls (chunks end at its block's end), so the choice is the same however a sweep
    is chunked."""
    group = harvest_codes(rows)[0]
    score = rows["validation_nrmse"].to_numpy(np.float64)
    score = np.where(np.isfinite(score), score, np.inf)
    order = np.lexsort((np.arange(len(rows)), score, group))
    first = np.ones(len(rows), bool)
    first[1:] = group[order][1:] != group[order][:-1]
    chosen = np.zeros(len(rows), bool)
    chosen[order[first]] = np.isfinite(score[order[first]])
    return chosen


def shared_arrays(data):
    """The task's device arrays that every network of a sweep reads (a pytree)."""
    if isinstance(data, SequenceData):
        return sequences_shared(data)
    return (jnp.asarray(data.teacher), jnp.asarray(data.inputs))


def sequences_shared(data: SequenceData) -> sequences.Shared:
    """:class:`esnsweep.core.sequences.Shared` of a sequence task (host-side indexing)."""
    from esnsweep.core.taskdata import TEST, TRAIN, WASHOUT

    role = data.role[:, 1:].T  # (T, S)
    s = data.n_sequences
    k = data.free_run
    free_start = np.int32(0)
    free_truth = np.zeros((k, data.n_outputs))
    if data.objective == "classify":
        seq_roles = data.sequence_roles()
        train, test = np.flatnonzero(seq_roles == TRAIN), np.flatnonzero(seq_roles == TEST)
        onehot = np.eye(data.n_classes)[data.labels[train]]
        targets = (onehot, data.labels[test].astype(np.int32))
        after = (role != WASHOUT).astype(np.float64)
        weights = after / np.maximum(after.sum(axis=0, keepdims=True), 1)
        rows, feature_rows = (train.astype(np.int32), test.astype(np.int32)), data.last_rows()
        teacher = np.zeros(data.inputs.shape[:2] + (data.n_classes,))
    else:
        train, test = data.rows(TRAIN), data.rows(TEST)
        flat_targets = np.swapaxes(data.targets[:, 1:], 0, 1).reshape(-1, data.n_outputs)
        targets = (flat_targets[train], flat_targets[test])
        rows, feature_rows = (train, test), np.zeros(s, np.int32)
        weights = np.zeros((1, 1))
        teacher = data.targets
        if k:
            free_start = np.int32(train[-1])
            free_truth = flat_targets[test[:k]]
    scale = (data.target_scale if data.target_scale is not None
             else np.ones(data.n_outputs))
    return sequences.Shared(
        inputs=jnp.asarray(data.inputs, jnp.float64), teacher=jnp.asarray(teacher, jnp.float64),
        noisy=jnp.asarray(role != TEST), test_mask=jnp.asarray(role == TEST),
        train_rows=jnp.asarray(rows[0]), test_rows=jnp.asarray(rows[1]),
        train_targets=jnp.asarray(targets[0]), test_targets=jnp.asarray(targets[1]),
        free_start=jnp.asarray(free_start), free_truth=jnp.asarray(free_truth, jnp.float64),
        feature_rows=jnp.asarray(feature_rows), feature_weights=jnp.asarray(weights),
        scale=jnp.asarray(scale, jnp.float64))


@functools.lru_cache(maxsize=None)
def batched_runner(s: esn.Settings, micro: int, calls: int, recorded: bool = False,
                   slots: int = 0):
    """jit of ``lax.map`` over ``calls`` micro-batches of ``vmap`` of the bucket's network
    function (cached: compiled once per bucket). Takes and returns ``calls * micro``
    networks (with ``slots``, harvests: then also their ``ridges`` (b, slots) and
    ``counts`` (b,), and every output gains a (slots,) axis) and the shared arrays; with
    ``recorded`` it also takes their raw radii ``(rho, redraws)`` (``shared_radii``)."""
    fn = network_function(s, slots)

    def element(p, *rest):
        *own, sh = rest
        r = own.pop() if recorded else None
        return fn(p, *own, sh, r)

    own_count = 1 + (2 if slots else 0) + (1 if recorded else 0)
    per_batch = jax.vmap(element, in_axes=(0,) * own_count + (None,))

    def run(*args):
        *own, shared = args
        split = jax.tree_util.tree_map(lambda a: a.reshape((calls, micro) + a.shape[1:]), own)
        out = jax.lax.map(lambda o: per_batch(*o, shared), split)
        return jax.tree_util.tree_map(lambda a: a.reshape((calls * micro,) + a.shape[2:]), out)

    return jax.jit(run)


# The pytrees a bucket's program takes and returns, by name in a saved program (a JAX
# without the registry exports in memory only: programs_dir).
_NAMED = hasattr(export, "register_namedtuple_serialization")
for _tuple in (esn.NetworkParams, esn.Result, sequences.Shared, sequences.Result,
               reservoir.Sparse) if _NAMED else ():
    export.register_namedtuple_serialization(
        _tuple, serialized_name=f"esnsweep.{_tuple.__module__.rsplit('.', 1)[-1]}."
                                f"{_tuple.__name__}")


@functools.lru_cache(maxsize=None)
def _source_digest() -> str:
    """sha256 of this package's Python sources: a saved program is valid for one code."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def program_key(s: esn.Settings, micro: int, calls: int, recorded: bool, args,
                slots: int = 0) -> str:
    """What a bucket's traced program depends on: the code (this package's, JAX's), the
    backend, the static settings, the batch shape and the arguments' shapes and dtypes."""
    import jaxlib

    leaves, tree = jax.tree_util.tree_flatten(args)
    config = {k: str(getattr(jax.config, k, None)) for k in (
        "jax_enable_x64", "jax_threefry_partitionable", "jax_default_prng_impl",
        "jax_default_matmul_precision", "jax_numpy_rank_promotion")}
    text = repr((jax.__version__, jaxlib.__version__, _source_digest(), jax.default_backend(),
                 repr(s), micro, calls, recorded, slots, str(tree),
                 [(tuple(a.shape), str(a.dtype)) for a in leaves], sorted(config.items())))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def programs_dir() -> Path | None:
    """Where traced programs are kept between processes (``cache_dir()/programs``), or None
    when ``ESNSWEEP_COMPILATION_CACHE=0`` or this JAX cannot serialise them (that needs the
    ``flatbuffers`` package and JAX >= 0.4.32's pytree registry)."""
    if os.environ.get("ESNSWEEP_COMPILATION_CACHE", "1") == "0" or not _NAMED:
        return None
    try:
        import flatbuffers  # noqa: F401
    except ImportError:
        return None
    return cache_dir() / "programs"


_programs: dict = {}  # program_key -> compiled program, in this process
_compiling = threading.Lock()


def compiled_runner(s: esn.Settings, micro: int, calls: int, recorded: bool, args,
                    slots: int = 0):
    """:func:`batched_runner`'s program for abstract ``args``, compiled; the same callable.

    Tracing and lowering a bucket's program costs 0.3-0.8 s of Python in every process
    that runs it (each worker, each job), more than loading its executable from the
    persistent compilation cache. So the traced program is exported once
    (:mod:`jax.export`, StableHLO) and saved under :func:`programs_dir` by
    :func:`program_key`; a later process deserialises it (milliseconds) instead of tracing.
    Every process runs the exported form, saved or not, so a network's result does not
    depend on whether a program was found (and it equals the plain ``jit``'s, tested).
    """
    key = program_key(s, micro, calls, recorded, args, slots)
    with _compiling:  # one compile per program and process (the compile thread and the main)
        if key in _programs:
            return _programs[key]
        folder = programs_dir()
        path = folder / f"{key}.jaxexport" if folder is not None else None
        exp = None
        if path is not None and path.is_file():
            try:
                exp = export.deserialize(bytearray(path.read_bytes()))
            except Exception:  # a truncated or foreign file: traced again and replaced
                exp = None
        if exp is None:
            exp = export.export(batched_runner(s, micro, calls, recorded, slots))(*args)
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
                tmp.write_bytes(exp.serialize())
                os.replace(tmp, path)  # whole or absent: workers may race for the same one
        _programs[key] = jax.jit(exp.call).lower(*args).compile()
        return _programs[key]


@functools.lru_cache(maxsize=None)
def radius_runner(s: esn.Settings, micro: int):
    """jit of ``vmap(esn.raw_radius)`` over one micro-batch of the bucket's size."""
    return jax.jit(jax.vmap(lambda p: esn.raw_radius(p, s)))


class Engine:
    """Runs tables of networks of one sweep and returns one result row per network.

    ``cfg``: the validated sweep config (its ``task``, ``esn``, ``grid``, ``seed``,
    ``memory_budget_mb``, ``batch_size``); ``data``: the task's sequences, from its study.
    """

    def __init__(self, cfg, data: TaskData, memory_budget_mb: float | None = None,
                 batch_size: int | None = None):
        self.cfg = cfg
        self.task = cfg.task
        self.esn = cfg.esn
        self.data = data
        self.features = grid.features(cfg.grid)
        self.shared = shared_arrays(data)
        self.memory_budget = (memory_budget_mb or cfg.memory_budget_mb) * 2**20
        self.fixed_batch = batch_size if batch_size is not None else cfg.batch_size
        self.timings = Timings()
        self._compiled: set = set()
        self._executables: dict = {}
        self._compiler = None
        # Under common random numbers the networks of a replicate that differ only in their
        # scaling share one raw reservoir: its spectral radius is computed once for them.
        self.shares_radii = cfg.grid["pairing"] == "common" and bool(
            cfg.esn.get("recurrent", True))
        # Rows that differ only in their ridge share one harvest: a device call's unit is a
        # harvest with this many ridge values (0: a network, the pinv readout).
        self.slots = grid.ladder_slots(cfg.grid, cfg.esn.get("readout"))

    def _abstract_args(self, n_pad: int, width: int = 0):
        b = self.batch_size(n_pad, width)
        params = esn.NetworkParams(
            key=jax.ShapeDtypeStruct((b, 2), jnp.uint32),
            **{a.name: jax.ShapeDtypeStruct((b,), a.dtype) for a in grid.GRID_AXES})
        own = (params,)
        if self.slots:
            own += (jax.ShapeDtypeStruct((b, self.slots), jnp.float64),
                    jax.ShapeDtypeStruct((b,), jnp.int32))
        if self.shares_radii:
            own += ((jax.ShapeDtypeStruct((b,), jnp.float64),
                     jax.ShapeDtypeStruct((b,), jnp.int32)),)
        return (*own, self.shared)

    def precompile(self, bucket_list) -> None:
        """Compile the programs of the given buckets ``(n_pad, row_width)``, in order, on a
        background thread.

        XLA compiles with the GIL released, so bucket k+1 compiles on the second core while
        bucket k runs; a sweep over many sizes then pays for about one compile.
        """
        from concurrent.futures import ThreadPoolExecutor

        if self._compiler is None:
            self._compiler = ThreadPoolExecutor(1, thread_name_prefix="esnsweep-compile")
        for n_pad, width in bucket_list:
            s = self.settings(int(n_pad), int(width))
            if s in self._executables:
                continue
            args = self._abstract_args(int(n_pad), int(width))
            shape = self.batch_shape(int(n_pad), int(width))
            self._executables[s] = self._compiler.submit(
                compiled_runner, s, *shape, self.shares_radii, args, self.slots)

    def close(self) -> None:
        if self._compiler is not None:
            self._compiler.shutdown(wait=True, cancel_futures=True)
            self._compiler = None

    def settings(self, n_pad: int, width: int = 0) -> esn.Settings:
        return settings_for(self.esn, self.data, n_pad, **self.features, row_width=width)

    def batch_shape(self, n_pad: int, width: int = 0) -> tuple[int, int]:
        """``(micro, calls)`` of a bucket (``settings.batch_shape``)."""
        return batch_shape(self.settings(n_pad, width), self.memory_budget, self.fixed_batch)

    def batch_size(self, n_pad: int, width: int = 0) -> int:
        """Networks per device call of a bucket."""
        micro, calls = self.batch_shape(n_pad, width)
        return micro * calls

    def buckets(self, rows: pd.DataFrame) -> list[tuple[int, int]]:
        """The bucket ``(n_pad, row_width)`` of every network of ``rows``."""
        return buckets(rows, self.esn.get("matrix", "auto"))

    def run(self, rows: pd.DataFrame, progress=None) -> pd.DataFrame:
        """Run the networks of ``rows`` (any mix of sizes); result rows in the same order."""
        keys = np.array(self.buckets(rows), dtype=np.int64).reshape(len(rows), 2)
        parts = []
        for n_pad, width in sorted({tuple(k) for k in keys.tolist()}):
            sub = rows[(keys[:, 0] == n_pad) & (keys[:, 1] == width)]
            part = self._run_bucket(sub, int(n_pad), progress, int(width))
            over = part.pop("row_overflow").to_numpy()
            if over.any():  # a row outgrew its width: those networks again, dense
                again = self._run_bucket(sub[over], int(n_pad), None, 0)
                again.pop("row_overflow")
                part = pd.concat([part[~over], again], ignore_index=True)
            parts.append(part)
        out = pd.concat(parts, ignore_index=True)
        out = out.set_index("network_id").loc[rows["network_id"].to_numpy()].reset_index()
        if "validation_nrmse" in out:
            out["ridge_chosen"] = ridge_chosen(out)
        return out

    def params(self, batch: pd.DataFrame, size: int) -> esn.NetworkParams:
        """Per-network parameters of ``batch`` (NumPy), filled up to ``size`` networks with
        copies of its first network."""
        n = len(batch)
        fill = np.concatenate([np.arange(n), np.zeros(size - n, dtype=np.int64)])
        take = batch.iloc[fill]
        keys = network_keys(self.cfg.seed, self.cfg.grid["pairing"], take["rng_stream"])
        return esn.NetworkParams(
            key=np.asarray(keys),
            **{a.name: take[a.name].to_numpy(a.dtype) for a in grid.GRID_AXES})

    def _run_bucket(self, sub: pd.DataFrame, n_pad: int, progress,
                    width: int = 0) -> pd.DataFrame:
        """All networks of one bucket: device batches of a fixed size, dispatched without
        waiting (XLA runs them back to back while Python prepares the next), then one
        result table (with a ``row_overflow`` column for :meth:`run`). A batch's unit is a
        network, or with a ridge ladder a harvest (:func:`ladder_groups`)."""
        s = self.settings(n_pad, width)
        b = self.batch_size(n_pad, width)
        n = len(sub)
        if self.slots:
            first, ridges, counts, group, slot = ladder_groups(sub, self.slots)
            units = sub.iloc[first]
        else:
            units, counts = sub, np.ones(n, np.int32)
        n_units = len(units)
        calls = -(-n_units // b)
        params = self.params(units, calls * b)
        fill = np.concatenate([np.arange(n_units), np.zeros(calls * b - n_units, np.int64)])
        ladder = (ridges[fill], counts[fill]) if self.slots else ()
        future = self._executables.get(s)
        t0 = time.perf_counter()
        if future is not None:
            runner = future.result()
        else:
            runner = compiled_runner(s, *self.batch_shape(n_pad, width), self.shares_radii,
                                     self._abstract_args(n_pad, width), self.slots)
        radii = self.shared_radii(params, s) if self.shares_radii else None
        compiles = s not in self._compiled
        pending = []
        for k in range(calls):
            batch_params = jax.tree_util.tree_map(lambda a: a[k * b : (k + 1) * b], params)
            own = (batch_params, *(a[k * b : (k + 1) * b] for a in ladder))
            if radii is not None:
                own += (tuple(r[k * b : (k + 1) * b] for r in radii),)
            pending.append(runner(*own, self.shared))
            if compiles and k == 0:  # the first call of a bucket compiles: timed apart
                jax.block_until_ready(pending[0])
                self._compiled.add(s)
                self.timings.compile_s += time.perf_counter() - t0
                t0 = time.perf_counter()
        done = []
        for k, result in enumerate(pending):
            done.append(jax.tree_util.tree_map(np.asarray, result))
            if progress is not None:
                progress(int(counts[k * b : (k + 1) * b].sum()))
        dt = time.perf_counter() - t0
        result = jax.tree_util.tree_map(lambda *a: np.concatenate(a)[:n_units], *done)
        if self.slots:  # each row's value from its harvest's slot
            result = jax.tree_util.tree_map(lambda a: a[group, slot], result)
        self.timings.compute_s += dt
        # the rows of the non-compiling calls: their units from the second call on
        late = (group if self.slots else np.arange(n)) >= (b if compiles else 0)
        timed = int(late.sum())
        if timed > 0:
            sizes, count_of = np.unique(sub["n_units"].to_numpy()[late], return_counts=True)
            for size, count in zip(sizes, count_of):
                entry = self.timings.per_size.setdefault(int(size), [0, 0.0])
                entry[0] += int(count)
                entry[1] += dt * count / timed
        self.timings.networks += n
        out = self._rows(sub, result, s)
        out["row_overflow"] = np.asarray(result.overflow, bool)
        return out

    def shared_radii(self, params: esn.NetworkParams, s: esn.Settings):
        """``(rho, redraws)`` per network, computed once per distinct raw reservoir (key,
        size, connectivity) in micro-batches of the bucket's size, so a network's radius
        depends only on its raw reservoir, never on which networks share the batch."""
        ident = np.column_stack([params.key.astype(np.float64), params.n_units,
                                 params.connectivity])
        _, first, inverse = np.unique(ident, axis=0, return_index=True, return_inverse=True)
        micro = self.batch_shape(s.n_pad, s.row_width)[0]
        fill = np.concatenate([first, np.full(-len(first) % micro, first[0])])
        fn = radius_runner(s, micro)
        rho, redraws = [], []
        for i in range(0, len(fill), micro):
            p = jax.tree_util.tree_map(lambda a: a[fill[i : i + micro]], params)
            r, t = fn(p)
            rho.append(np.asarray(r))
            redraws.append(np.asarray(t))
        rho = np.concatenate(rho)[: len(first)][inverse.reshape(-1)]
        redraws = np.concatenate(redraws)[: len(first)][inverse.reshape(-1)]
        return rho, redraws

    def _rows(self, batch: pd.DataFrame, r: esn.Result, s: esn.Settings) -> pd.DataFrame:
        return rows.result_rows(batch, r, self.cfg, self.data, s.n_pad, s.row_width)
