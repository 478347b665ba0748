"""The sweep grid: one row per network, in a canonical order that fixes ``network_id``.

Order (outermost first): ``n_units``, ``connectivity``, ``spectral_radius``,
``feedback_range``, ``input_scaling``, ``noise_level``, ``replicate``, each in the order the
config lists it (single-valued axes do not change the ids). ``network_id`` is
the row index. Networks of one size are contiguous, which the engine uses to batch them.

Random streams: a network's key is ``fold_in(fold_in(PRNGKey(seed), pairing_code),
rng_stream)``. With ``pairing=independent`` (code 0) ``rng_stream = network_id``: every
network has its own reservoir. With ``pairing=common`` (code 1) ``rng_stream`` is the index
of the network's ``(n_units, connectivity, replicate)`` group, so networks that differ only in
spectral radius or feedback range share the raw reservoir and feedback matrices
(W = lambda * W0 / rho(W0), W_fb = r * B_fb) -- common random numbers.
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
)
AXES = tuple(a.name for a in GRID_AXES)
AXIS = {a.name: a for a in GRID_AXES}
PAIRING_CODES = {"independent": 0, "common": 1}


def n_networks(grid: dict) -> int:
    n = grid["replicates"]
    for axis in AXES:
        n *= len(grid[axis])
    return n


def build(grid: dict) -> pd.DataFrame:
    """The network table: network_id, the four axes, replicate, rng_stream."""
    sizes = [len(grid[a]) for a in AXES] + [grid["replicates"]]
    idx = np.indices(sizes).reshape(len(sizes), -1)
    table = pd.DataFrame({"network_id": np.arange(idx.shape[1], dtype=np.int64)})
    for k, axis in enumerate(AXES):
        values = np.asarray(grid[axis], dtype=np.int64 if axis == "n_units" else np.float64)
        table[axis] = values[idx[k]]
    rep = len(AXES)
    table["replicate"] = idx[rep].astype(np.int64)
    if grid["pairing"] == "independent":
        table["rng_stream"] = table["network_id"]
    else:
        group = (idx[0] * sizes[1] + idx[1]) * sizes[rep] + idx[rep]
        table["rng_stream"] = group.astype(np.int64)
    return table


def counts_by_size(grid: dict) -> dict[int, int]:
    per_size = n_networks(grid) // len(grid["n_units"])
    return {int(n): per_size for n in grid["n_units"]}


def shard(table: pd.DataFrame, index: int, count: int) -> pd.DataFrame:
    """Shard ``index`` of ``count``: network ids with ``id % count == index``.

    Interleaving keeps every shard's mix of reservoir sizes (and so its run time) alike.
    """
    return table[table["network_id"] % count == index]
