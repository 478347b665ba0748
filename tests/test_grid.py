import numpy as np
import pandas as pd
import pytest

from esnsweep.runtime import config

from esnsweep.core import grid


@pytest.mark.parametrize("name,total", [("motor_primitives/set1", 11_340),
                                        ("motor_primitives/set2", 30_800),
                                        ("motor_primitives/set3", 19_600)])
def test_paper_grid_counts(name, total, tmp_path):
    cfg = config.validate(config.compose([f"sweep={name}", f"output_dir={tmp_path}"]))
    assert grid.n_networks(cfg.grid) == total
    table = grid.build(cfg.grid)
    assert len(table) == total and table["network_id"].is_unique
    assert len(table.drop_duplicates(list(grid.AXES) + ["replicate"])) == total


def test_set2_has_twenty_feedback_ranges(tmp_path):
    cfg = config.validate(config.compose(["sweep=motor_primitives/set2", f"output_dir={tmp_path}"]))
    r = cfg.grid["feedback_range"]
    assert len(r) == 20 and min(r) == 1e-15 and max(r) == 1.0
    assert cfg.grid["n_units"] == list(range(10, 21))


def test_shards_partition_the_grid(cfg_factory):
    table = grid.build(cfg_factory().grid)
    shards = [grid.shard(table, i, 3) for i in range(3)]
    ids = sorted(i for s in shards for i in s["network_id"])
    assert ids == list(table["network_id"])


@pytest.mark.parametrize("pairing", ["common", "independent"])
def test_a_shard_built_alone_is_that_shard_of_the_whole_grid(cfg_factory, pairing):
    """A shard job builds only its own rows (a 1,000-shard job of a 6-million-network grid
    would otherwise build all 6 million in each job); a design is drawn whole."""
    for extra in ([], ["grid.design=sobol", "grid.samples=16",
                       "grid.spectral_radius={low: 0.5, high: 1.0}"]):
        cfg = cfg_factory("grid.n_units=[5,7]", "grid.replicates=3", f"grid.pairing={pairing}",
                          *extra)
        whole = grid.build(cfg.grid, cfg.seed)
        for i, n in ((0, 1), (0, 4), (3, 4), (5, 7), (40, 50)):
            pd.testing.assert_frame_equal(
                grid.build_shard(cfg.grid, cfg.seed, i, n),
                grid.shard(whole, i, n).reset_index(drop=True))


def test_network_ids_follow_canonical_order(cfg_factory):
    cfg = cfg_factory("grid.n_units=[5,7]", "grid.replicates=2")
    t = grid.build(cfg.grid)
    assert list(t["n_units"].iloc[[0, len(t) - 1]]) == [5, 7]
    assert list(t["replicate"].iloc[:3]) == [0, 1, 0]


def test_chunks_and_pieces_end_where_a_ridge_ladders_block_ends():
    """A ridge ladder's rows lie in one block of ids; chunks and the workers' pieces end at
    a block's end, so no harvest is split between two device calls of two chunks."""
    from esnsweep.runtime import sweep
    from esnsweep.runtime.workers import Pieces

    g = {"design": "grid", "pairing": "independent", "replicates": 3,
         **{a: [grid.DEFAULTS.get(a, 0.5)] for a in grid.AXES}}
    g.update(n_units=[20], connectivity=[1.0], spectral_radius=[0.8, 0.9],
             ridge=[1e-6, 1e-4, 1e-2], input_bias=[0.0, 0.1])
    table = grid.build(g, 0)
    blocks = grid.harvest_blocks(g, table["network_id"])
    assert len(set(blocks)) == 2
    key = [a for a in grid.AXES if a != "ridge"] + ["replicate"]
    assert (table.groupby(key)["network_id"].agg(lambda i: len(set(blocks[i]))) == 1).all()
    chunks = sweep.plan_chunks(table, 7, grid=g)
    assert [len(c) for c in chunks] == [18, 18]
    assert [len(c) for c in sweep.plan_chunks(table, 7)] == [7, 7, 7, 7, 7, 1]
    pieces = Pieces(table, "dense", {(20, 0): 4}, chunk_size=7, n_workers=2, grid=g)
    sizes = []
    while (piece := pieces.next(0)) is not None:
        sizes.append(len(piece))
    assert sizes == [18, 18]
    single = dict(g, ridge=[1e-4])
    np.testing.assert_array_equal(grid.harvest_blocks(single, [3, 4]), [3, 4])
