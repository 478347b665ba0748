"""The sweep grid: one row per network, in a canonical order that fixes ``network_id``.

Order (outermost first): ``n_units``, ``connectivity``, ``spectral_radius``,
``feedback_range``, ``input_scaling``, ``noise_level``, ``leak_rate``, ``ridge``,
``input_bias``, ``replicate``, each in the order the config lists it (single-valued axes do
not change the ids, so the axes added later left every earlier sweep's ids as they were).
``network_id`` is the row index. Networks of one size are contiguous, which the engine uses
to batch them.

Random streams: a network's key is ``fold_in(fold_in(PRNGKey(seed), pairing_code),
rng_stream)``. With ``pairing=independent`` (code 0) ``rng_stream`` is the ``network_id`` of
the network's first ridge value: every network has its own reservoir, shared only by the
networks that differ from it in ``ridge`` alone (the ridge is a readout axis: a ladder of
ridge values is one harvest, ``esnsweep.core.engine.ladder_groups``). With
``pairing=common`` (code 1) ``rng_stream`` is the index
of the network's ``(n_units, connectivity, replicate)`` group, so networks that differ only in
spectral radius or feedback range share the raw reservoir and feedback matrices
(W = lambda * W0 / rho(W0), W_fb = r * B_fb) -- common random numbers. ``grid.stream_offset``
is added to every stream (a rerun of one network of a larger sweep gives it its stream).

Designs (``grid.design``): ``grid`` is the full factorial grid above; ``sobol``, ``lhs`` and
``random`` draw ``grid.samples`` points from the axes given as ranges ``{low, high, log}``
or lists (each value equally likely), each point ``grid.replicates`` networks; under
``pairing=common`` a design's networks of one replicate share their random numbers.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept hyperparameter: its config key ``grid.<name>``, parquet column and field of
    :class:`esnsweep.core.esn.NetworkParams`; its values' dtype on the device; the values it
    allows (``low``/``high`` bounds, open at ``low`` if ``low_open``) and how to say so."""

    name: str
    integer: bool
    low: float
    low_open: bool
    high: float | None
    allowed: str

    @property
    def dtype(self):
        """The device dtype of its values (NumPy; the engine's float64 dynamics)."""
        return np.int32 if self.integer else np.float64


# Outermost first: the order that fixes network ids (and NetworkParams' fields).
GRID_AXES = (
    Axis("n_units", True, 1, False, 4096, "integers in 1..4096"),
    Axis("connectivity", False, 0, True, 1, "numbers in (0, 1]"),
    Axis("spectral_radius", False, 0, True, None, "numbers > 0"),
    Axis("feedback_range", False, 0, False, None, "numbers >= 0"),
    Axis("input_scaling", False, 0, False, None, "numbers >= 0"),
    Axis("noise_level", False, 0, False, None, "numbers >= 0"),
    Axis("leak_rate", False, 0, True, 1, "numbers in (0, 1]"),
    Axis("ridge", False, 0, False, None, "numbers >= 0"),
    Axis("input_bias", False, 0, False, None, "numbers >= 0"),
)
AXES = tuple(a.name for a in GRID_AXES)
# The value of an axis that leaves the papers' network unchanged (none for the others).
DEFAULTS = {"input_scaling": 0.0, "noise_level": 0.0, "leak_rate": 1.0, "ridge": 0.0,
            "input_bias": 0.0}
AXIS = {a.name: a for a in GRID_AXES}
PAIRING_CODES = {"independent": 0, "common": 1}


DESIGNS = ("grid", "sobol", "random", "lhs")
# Seeds the design's sampler apart from the networks' streams (same root seed).
DESIGN_STREAM = 0xD5E1


def is_range(values) -> bool:
    """An axis given as ``{low, high, log}`` (sampled by a design) rather than values."""
    return isinstance(values, dict)


def extent(grid: dict, axis: str) -> tuple[float, float]:
    """Smallest and largest value axis ``axis`` can take in ``grid`` (a range's bounds)."""
    v = grid[axis]
    return (v["low"], v["high"]) if is_range(v) else (min(v), max(v))


def features(grid: dict) -> dict:
    """The dynamics' static switches a sweep needs (compiled in only when used, so the
    default network runs the code it always ran): state noise, leaky integration, bias,
    output feedback (read by input-driven sequence tasks only)."""
    return {"noise": extent(grid, "noise_level")[1] > 0,
            "leaky": extent(grid, "leak_rate")[0] < 1,
            "bias": extent(grid, "input_bias")[1] > 0,
            "feedback": extent(grid, "feedback_range")[1] > 0}


def n_networks(grid: dict) -> int:
    if grid.get("design", "grid") != "grid":
        return grid["samples"] * grid["replicates"]
    n = grid["replicates"]
    for axis in AXES:
        n *= len(grid[axis])
    return n


def build(grid: dict, seed: int | None = None) -> pd.DataFrame:
    """The network table: network_id, the axes, replicate, design_point, rng_stream.

    ``design_point`` is the hyperparameter point a network belongs to (its grid cell, its
    design sample, its search trial); the ``replicates`` networks of a point differ only in
    their random stream. A design other than the full grid needs the sweep's ``seed``.
    """
    if grid.get("design", "grid") != "grid":
        if seed is None:
            raise ValueError("a sampled design needs the sweep's seed")
        table = _design_table(grid, seed)
        table["rng_stream"] += grid.get("stream_offset", 0)
        return table
    return grid_rows(grid, np.arange(n_networks(grid), dtype=np.int64))


def grid_rows(grid: dict, ids) -> pd.DataFrame:
    """The rows of the full grid's networks ``ids``, in that order (network_id = the
    row-major index over the axes in ``AXES`` order, then the replicate), computed from the
    ids alone: a worker builds the rows of the pieces it is given, not the table."""
    ids = np.asarray(ids, dtype=np.int64)
    sizes = [len(grid[a]) for a in AXES] + [grid["replicates"]]
    idx = np.unravel_index(ids, sizes)
    table = pd.DataFrame({"network_id": ids})
    for k, axis in enumerate(AXES):
        values = np.asarray(grid[axis], dtype=np.int64 if axis == "n_units" else np.float64)
        table[axis] = values[idx[k]]
    rep = len(AXES)
    table["replicate"] = np.asarray(idx[rep], dtype=np.int64)
    table["design_point"] = table["network_id"] // grid["replicates"]
    if grid["pairing"] == "independent":
        # The ridge is a readout axis: its values share their network's stream (the id of
        # the network with the first ridge value), so a ladder is one harvest.
        ridge = AXES.index("ridge")
        stride = int(np.prod(sizes[ridge + 1 :]))
        table["rng_stream"] = table["network_id"] - np.asarray(idx[ridge], np.int64) * stride
    else:
        group = (idx[0] * sizes[1] + idx[1]) * sizes[rep] + idx[rep]
        table["rng_stream"] = np.asarray(group, dtype=np.int64)
    table["rng_stream"] += grid.get("stream_offset", 0)
    return table


def ladder_slots(grid: dict, readout: str | None) -> int:
    """Ridge values one harvest serves (``esnsweep.core.engine.ladder_groups``): with the
    ridge readout the distinct values of a listed ``grid.ridge`` (a range, sampled per
    point, gives 1), else 0 (no ladder: the pinv readout runs as it always did)."""
    if readout != "ridge":
        return 0
    values = grid["ridge"]
    return 1 if is_range(values) else len(set(values))


def harvest_blocks(grid: dict, ids) -> np.ndarray:
    """A block number per network id such that the networks sharing a harvest (a ridge
    ladder's values, ``esnsweep.core.engine.ladder_groups``) have the same: in a full grid
    with several ridge values, the id's block of ``len(ridge) * len(input_bias) *
    replicates`` networks (the axes inside ``ridge`` in id order); else the id itself.
    Chunks and workers' pieces end at a block's end, so a harvest is computed once."""
    ids = np.asarray(ids, dtype=np.int64)
    if grid.get("design", "grid") != "grid" or len(grid["ridge"]) < 2:
        return ids
    inner = AXES[AXES.index("ridge"):]
    block = int(np.prod([len(grid[a]) for a in inner])) * grid["replicates"]
    return ids // block


def block_ends(blocks: np.ndarray, size: int) -> list[int]:
    """Cut positions of a run of rows with ``blocks`` (their :func:`harvest_blocks`, in
    order) into pieces of about ``size`` rows that end where a block ends (a piece is
    longer than ``size`` only to finish its last block)."""
    n = len(blocks)
    changes = np.flatnonzero(np.diff(blocks)) + 1
    ends, start = [], 0
    while start < n:
        k = np.searchsorted(changes, start + size)
        stop = int(changes[k]) if k < len(changes) else n
        ends.append(stop)
        start = stop
    return ends


def build_shard(grid: dict, seed: int | None, index: int, count: int) -> pd.DataFrame:
    """``shard(build(grid, seed), index, count)`` (reindexed from 0) without the whole table
    for a full grid: shard ``i`` of 1,000 of a 6-million-network grid builds its 6,000 rows,
    not 6 million. A sampled design is drawn whole (its points depend on each other)."""
    if grid.get("design", "grid") != "grid":
        return shard(build(grid, seed), index, count).reset_index(drop=True)
    return grid_rows(grid, np.arange(index, n_networks(grid), count, dtype=np.int64))


def sample_unit(design: str, n: int, d: int, seed: int) -> np.ndarray:
    """``n`` points of the unit cube [0, 1)^d: scrambled Sobol', Latin hypercube or plain
    uniform draws (scipy.stats.qmc), from a NumPy stream of ``(seed, DESIGN_STREAM)``.

    Sobol' points keep their balance properties for powers of two; other counts take the
    first ``n`` points of the sequence (scipy's warning about that is silenced, the README
    says it)."""
    import warnings

    from scipy.stats import qmc

    rng = np.random.default_rng([seed, DESIGN_STREAM])
    if design == "random":
        return rng.random((n, d))
    sampler = (qmc.Sobol(d, scramble=True, rng=rng) if design == "sobol"
               else qmc.LatinHypercube(d, rng=rng))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return sampler.random(n)


def scale(values, u: np.ndarray, integer: bool) -> np.ndarray:
    """Map unit draws ``u`` (n,) onto an axis: a range ``{low, high, log}`` (integers:
    every integer in [low, high] equally likely, or log-uniformly), or a list (each value
    equally likely)."""
    if not is_range(values):
        k = len(values)
        return np.asarray(values)[np.minimum((u * k).astype(np.int64), k - 1)]
    low, high, log = float(values["low"]), float(values["high"]), bool(values["log"])
    top = high + 1 if integer else high
    x = np.exp(np.log(low) + u * (np.log(top) - np.log(low))) if log else low + u * (top - low)
    if integer:
        return np.clip(np.floor(x), low, high).astype(np.int64)
    return np.clip(x, low, high)


def _design_table(grid: dict, seed: int) -> pd.DataFrame:
    """A sampled design: ``samples`` points, each ``replicates`` networks. Networks are
    numbered by (n_units, point, replicate), so a size's networks are contiguous (the engine
    batches by size); ``design_point`` keeps the sample's place in the sequence."""
    sampled = [a for a in GRID_AXES if is_range(grid[a.name]) or len(grid[a.name]) > 1]
    n = grid["samples"]
    u = sample_unit(grid["design"], n, len(sampled), seed)
    points = pd.DataFrame({"design_point": np.arange(n, dtype=np.int64)})
    for a in GRID_AXES:
        if a in sampled:
            points[a.name] = scale(grid[a.name], u[:, sampled.index(a)], a.integer)
        else:
            points[a.name] = grid[a.name][0]
        points[a.name] = points[a.name].astype(np.int64 if a.integer else np.float64)
    points = points.sort_values(["n_units", "design_point"], kind="stable")
    return expand(points, grid["replicates"], grid["pairing"])


def expand(points: pd.DataFrame, replicates: int, pairing: str) -> pd.DataFrame:
    """The network table of hyperparameter ``points`` (a table with every axis and
    ``design_point``, in network order): ``replicates`` networks per point. Streams:
    ``network_id`` (independent), or the replicate (common: a replicate's networks share
    their random numbers across the points)."""
    rep = np.tile(np.arange(replicates, dtype=np.int64), len(points))
    table = points.loc[points.index.repeat(replicates)].reset_index(drop=True)
    table.insert(0, "network_id", np.arange(len(table), dtype=np.int64))
    table["replicate"] = rep
    table = table[["network_id", *AXES, "replicate", "design_point"]]
    table["rng_stream"] = table["network_id"] if pairing == "independent" else table["replicate"]
    return table


def counts_by_size(grid: dict, seed: int | None = None) -> dict[int, int]:
    if grid.get("design", "grid") != "grid":
        counts = build(grid, seed)["n_units"].value_counts().sort_index()
        return {int(k): int(v) for k, v in counts.items()}
    per_size = n_networks(grid) // len(grid["n_units"])
    return {int(n): per_size for n in grid["n_units"]}


def shard(table: pd.DataFrame, index: int, count: int) -> pd.DataFrame:
    """Shard ``index`` of ``count``: network ids with ``id % count == index``.

    Interleaving keeps every shard's mix of reservoir sizes (and so its run time) alike.
    """
    return table[table["network_id"] % count == index]
