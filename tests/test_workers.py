"""How a job's networks are handed out to its worker processes (esnsweep.runtime.workers.Pieces):
each pending network exactly once, a piece within one bucket, whole device calls, shrinking
towards the end. The processes themselves (identical rows, resume, Ctrl-C, a killed parent)
are tested in test_store.py and test_hydra_app.py."""

import numpy as np
import pandas as pd
import pytest

from esnsweep.core import settings
from esnsweep.runtime.workers import Pieces


def _pending(sizes: dict[int, int], done: set = frozenset()) -> pd.DataFrame:
    """Networks of the sizes ``{n_units: count}``, ids interleaved across the sizes (as a
    grid's are), without the ids ``done``."""
    n_units = np.concatenate([np.full(c, n) for n, c in sizes.items()])
    order = np.random.default_rng(0).permutation(len(n_units))
    table = pd.DataFrame({"network_id": np.arange(len(n_units)), "n_units": n_units[order],
                          "connectivity": 1.0})
    return table[~table["network_id"].isin(done)]


def _drain(pieces: Pieces, speeds: list[float]) -> dict[int, list[list[int]]]:
    """Hand every piece out to workers of the given speeds (networks per time unit), each
    asking when its last piece is done, as the parent answers them: piece lists per worker."""
    clock = [0.0] * len(speeds)
    got: dict[int, list[list[int]]] = {j: [] for j in range(len(speeds))}
    while True:
        j = int(np.argmin(clock))
        piece = pieces.next(j)
        if piece is None:
            return got
        got[j].append(piece)
        clock[j] += len(piece) / speeds[j]


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_every_pending_network_once_in_whole_calls_of_one_bucket(workers):
    sizes = {10: 700, 20: 1300, 50: 90, 100: 5}
    pending = _pending(sizes, done=set(range(0, 2095, 7)))
    batch = {(settings.padded_size(n), 0): b for n, b in ((10, 64), (20, 64), (50, 8), (100, 8))}
    pieces = Pieces(pending, "dense", batch, chunk_size=256, n_workers=workers)
    got = _drain(pieces, [1.0 + j for j in range(workers)])
    flat = [i for lists in got.values() for piece in lists for i in piece]
    assert sorted(flat) == sorted(pending["network_id"])  # each exactly once, none done
    bucket = dict(zip(pending["network_id"], settings.buckets(pending, "dense")))
    for lists in got.values():
        for piece in lists:
            (key,) = {bucket[i] for i in piece}
            assert len(piece) <= 256 and piece == sorted(piece)
            # whole device calls, but for a bucket's last piece
            assert len(piece) % batch[key] == 0 or max(piece) == max(
                i for i in flat if bucket[i] == key), (key, len(piece))
    assert pieces.next(0) is None and pieces.remaining == 0


def test_pieces_shrink_so_unequal_workers_finish_together():
    pending = _pending({20: 6000})
    pieces = Pieces(pending, "dense", {(20, 0): 64}, chunk_size=2048, n_workers=2)
    got = _drain(pieces, [1.0, 1.6])  # one core 60 % faster than the other
    sizes = sorted((len(p) for lists in got.values() for p in lists), reverse=True)
    # A quarter of what is left in whole calls of 64, down to one call and the 48 left over.
    assert sizes[0] == 1536 and sizes[-2:] == [64, 48] and set(sizes[:-1]) <= {
        64 * k for k in range(1, 25)}
    done = [sum(map(len, got[j])) / s for j, s in ((0, 1.0), (1, 1.6))]
    # Each finishes within one device call of the other (64 networks at the slower speed).
    assert abs(done[0] - done[1]) <= 64 / 1.0
    # Fixed halves would have left the faster idle for 3,000 / 1.0 - 3,000 / 1.6 units.
    assert sum(map(len, got[1])) > 3400


def test_each_worker_starts_at_its_own_bucket_and_goes_round():
    pending = _pending({10: 64, 20: 64, 40: 16, 64: 8})
    batch = {(settings.padded_size(n), 0): b for n, b in ((10, 64), (20, 64), (40, 16), (64, 8))}
    pieces = Pieces(pending, "dense", batch, chunk_size=2048, n_workers=2)
    assert pieces.order(0) == [(12, 0), (20, 0), (40, 0), (64, 0)]
    assert pieces.order(1) == [(40, 0), (64, 0), (12, 0), (20, 0)]
    first = pieces.next(1)
    assert set(settings.buckets(pending.set_index("network_id").loc[first].reset_index(),
                                "dense")) == {(40, 0)}
