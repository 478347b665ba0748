"""Batching must not change a single bit: batched == unbatched, any batch or chunk size."""

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from esnsweep.core import engine, esn, grid, settings
from esnsweep.runtime import studies


def _engine(cfg, **kw):
    """The engine of a validated config, on its study's sequences."""
    return engine.Engine(cfg, studies.task_data(cfg), **kw)


METRICS = ["raw_spectral_radius", "reservoir_redraws", "readout_rank", "max_abs_w_out",
           "train_nrmse", "nrmse", "nrmse_mean", "nrmse_pooled", "nrmse_aligned",
           "saturation_fraction", "status"]


def _frame(rows):
    out = rows[["network_id", *METRICS]].copy()
    out["nmse"] = [tuple(v) for v in rows["nmse_per_output"]]
    return out.sort_values("network_id").reset_index(drop=True)


def test_batch_size_and_order_invariance(cfg_factory):
    cfg = cfg_factory("grid.n_units=[6,11,12]", "grid.feedback_range=[1e-15,0.08]",
                      "grid.spectral_radius=[0.6,1.0]", "grid.replicates=3")
    table = grid.build(cfg.grid)
    a = _engine(cfg, batch_size=64).run(table)
    b = _engine(cfg, batch_size=5).run(table.sample(frac=1.0, random_state=1))
    c = _engine(cfg, batch_size=1).run(table.iloc[::-1])
    pd.testing.assert_frame_equal(_frame(a), _frame(b), check_exact=True)
    pd.testing.assert_frame_equal(_frame(a), _frame(c), check_exact=True)


def test_batched_row_equals_unbatched_network(cfg_factory):
    cfg = cfg_factory("grid.n_units=[10]", "grid.feedback_range=[0.05]", "grid.replicates=4")
    table = grid.build(cfg.grid)
    eng = _engine(cfg, batch_size=8)
    rows = eng.run(table)
    s = eng.settings(settings.padded_size(10))
    keys = engine.network_keys(cfg.seed, "independent", table["rng_stream"])
    single = jax.jit(lambda p: esn.run_network(p, *eng.shared, s))
    for i in range(len(table)):
        r = table.iloc[i]
        p = esn.NetworkParams(keys[i], jnp.int32(r.n_units), jnp.float64(r.connectivity),
                              jnp.float64(r.spectral_radius), jnp.float64(r.feedback_range),
                              jnp.float64(0.0), jnp.float64(0.0), jnp.float64(1.0),
                              jnp.float64(0.0), jnp.float64(0.0))
        out = single(p)
        np.testing.assert_allclose(float(out.train_nrmse), rows["train_nrmse"].iloc[i], rtol=1e-9)
        # Unbatched jit uses another matmul kernel than the vmapped one: equal to rounding.
        np.testing.assert_allclose(float(out.raw_radius), rows["raw_spectral_radius"].iloc[i],
                                   rtol=1e-13)


def test_common_random_numbers_share_raw_reservoirs(cfg_factory):
    cfg = cfg_factory("grid.pairing=common", "grid.n_units=[8]", "grid.feedback_range=[0.01,1.0]",
                      "grid.spectral_radius=[0.5,0.9]", "grid.replicates=2")
    rows = _engine(cfg).run(grid.build(cfg.grid))
    per_rep = rows.groupby("replicate")["raw_spectral_radius"].nunique()
    assert (per_rep == 1).all()  # one raw matrix per replicate, scaled to each radius
    assert rows.groupby("replicate")["rng_stream"].nunique().eq(1).all()
    assert rows["raw_spectral_radius"].nunique() == 2


def test_memory_budget_bounds_batch_and_refuses_too_small(cfg_factory):
    eng = _engine(cfg_factory())
    one = settings.bytes_per_network(eng.settings(20))
    need = one * settings.micro_batch(20)
    fits = _engine(cfg_factory(f"memory_budget_mb={need / 2**20}"))
    assert fits.batch_size(20) == settings.micro_batch(20)
    # Below one cache-sized micro-batch, the micro-batch shrinks to what the budget holds
    # (a power of two) ...
    less = _engine(cfg_factory(f"memory_budget_mb={0.9 * need / 2**20}"))
    assert less.batch_size(20) == settings.micro_batch(20) // 2
    # ... and below one network the budget is refused in one line.
    tiny = _engine(cfg_factory(f"memory_budget_mb={0.9 * one / 2**20}"))
    try:
        tiny.batch_size(20)
    except MemoryError as e:
        assert "too small for one batch of 1 networks" in str(e) and "memory_budget_mb=" in str(e)
    else:
        raise AssertionError("a budget below one network must be refused")


def test_padding_ladder():
    assert [settings.padded_size(n) for n in (1, 10, 20, 21, 100, 257)] == [4, 12, 20, 24, 100, 320]
    # set 3's sizes: whole AVX2 vectors up to 64, 8 wide to 88, the paper's 100
    set3 = (25, 37, 50, 62, 75, 87, 100)
    assert [settings.padded_size(n) for n in set3] == [28, 40, 52, 64, 80, 88, 100]
    assert all(settings.padded_size(n) >= n for n in range(1, 600))


def test_micro_batch_rules_cpu_and_gpu(cfg_factory):
    # CPU: the padded size alone decides (cache-sized, power of two, 8..64).
    sizes = (12, 20, 32, 40, 64, 100)
    assert [settings.micro_batch(n, "cpu") for n in sizes] == [64, 64, 32, 16, 8, 8]
    # GPU: as many as the budget holds, a power of two, at most GPU_MICRO_BATCH.
    assert settings.micro_batch(100, "gpu", fit=455) == 256
    assert settings.micro_batch(20, "gpu", fit=10**6) == settings.GPU_MICRO_BATCH
    s = _engine(cfg_factory()).settings(100)
    budget = 3 * 2**30
    micro, calls = settings.batch_shape(s, budget, None, "gpu")
    assert micro * calls * settings.bytes_per_network(s) <= budget and calls == 1
    # micro is the largest power of two that fits, so a second one never does
    assert settings.batch_shape(s, budget, 10 * micro, "gpu") == (micro, 1)


def test_default_axes_run_the_same_network_when_the_switches_are_compiled_in(cfg_factory):
    """leak_rate = 1 and input_bias = 0 are today's network bit for bit, also when another
    network of the sweep compiles the leak or the bias in (common streams pair them up)."""
    base = ("grid.pairing=common", "grid.n_units=[8]", "grid.feedback_range=[0.05,1.0]",
            "grid.spectral_radius=[0.5,0.9]", "grid.replicates=2")
    plain = _engine(cfg_factory(*base)).run(grid.build(cfg_factory(*base).grid))
    keys = ["rng_stream", "spectral_radius", "feedback_range"]
    for extra in ("grid.leak_rate=[1.0,0.4]", "grid.input_bias=[0.0,0.3]"):
        cfg = cfg_factory(*base, extra)
        mixed = _engine(cfg).run(grid.build(cfg.grid))
        axis = extra.split("=")[0].split(".")[1]
        default = mixed[mixed[axis] == float(cfg.grid[axis][0])]
        other = mixed[mixed[axis] != float(cfg.grid[axis][0])]
        a = plain.sort_values(keys).reset_index(drop=True)
        b = default.sort_values(keys).reset_index(drop=True)
        for col in [m for m in METRICS if m != "status"]:
            np.testing.assert_array_equal(a[col].to_numpy(), b[col].to_numpy(), err_msg=col)
        # ... and the other value changes the networks (the switch does something).
        c = other.sort_values(keys).reset_index(drop=True)
        assert (c["train_nrmse"].to_numpy() != a["train_nrmse"].to_numpy()).all()


def test_designs_are_reproducible_and_inside_their_ranges(cfg_factory):
    ranges = ("grid.spectral_radius={low: 0.1, high: 1.5}",
              "grid.feedback_range={low: 1e-15, high: 1, log: true}",
              "grid.n_units={low: 5, high: 40}", "grid.connectivity=[0.2,0.9]")
    for design in ("sobol", "lhs", "random"):
        cfg = cfg_factory(f"grid.design={design}", "grid.samples=64", "grid.replicates=2",
                          *ranges)
        t = grid.build(cfg.grid, cfg.seed)
        pd.testing.assert_frame_equal(t, grid.build(cfg.grid, cfg.seed))  # same seed, same rows
        other = grid.build(cfg.grid, cfg.seed + 1)
        assert not np.array_equal(t["spectral_radius"], other["spectral_radius"])
        assert len(t) == 128 and t["network_id"].tolist() == list(range(128))
        assert t["design_point"].nunique() == 64
        assert t.groupby("design_point")["spectral_radius"].nunique().eq(1).all()
        assert t["spectral_radius"].between(0.1, 1.5).all()
        assert t["feedback_range"].between(1e-15, 1).all()
        # log-uniform: about half the points below the geometric mean 3e-8
        assert 0.3 < (t["feedback_range"] < 10**-7.5).mean() < 0.7
        assert t["n_units"].dtype == np.int64 and t["n_units"].between(5, 40).all()
        assert set(t["connectivity"]) == {0.2, 0.9}
        assert t["n_units"].is_monotonic_increasing  # one size's networks are contiguous
        if design != "random":  # stratified: every quarter of the radius range is hit
            quarters = np.floor((t["spectral_radius"] - 0.1) / 1.4 * 4).clip(0, 3)
            assert set(quarters) == {0, 1, 2, 3}


def test_common_pairing_computes_each_raw_radius_once_and_exactly(cfg_factory):
    # Under pairing=common the radius of a shared raw reservoir is computed once per distinct
    # (key, size, connectivity); the rows must still not depend on batching or order, and the
    # radius must be the one of that network's own raw matrix.
    cfg = cfg_factory("grid.pairing=common", "grid.n_units=[7,12]",
                      "grid.connectivity=[0.3,0.9]", "grid.feedback_range=[0.01,1.0]",
                      "grid.spectral_radius=[0.5,0.9]", "grid.replicates=3")
    table = grid.build(cfg.grid)
    eng = _engine(cfg, batch_size=64)
    assert eng.shares_radii
    a = eng.run(table)
    b = _engine(cfg, batch_size=5).run(table.sample(frac=1.0, random_state=2))
    pd.testing.assert_frame_equal(_frame(a), _frame(b), check_exact=True)
    per_raw = a.groupby(["rng_stream", "n_units", "connectivity"])["raw_spectral_radius"]
    assert per_raw.nunique().eq(1).all() and per_raw.ngroups == 3 * 2 * 2
    keys = engine.network_keys(cfg.seed, "common", table["rng_stream"])
    for i in (0, len(table) // 2, len(table) - 1):
        r = table.iloc[i]
        s = eng.settings(settings.padded_size(int(r.n_units)))
        row = a.set_index("network_id").loc[r.network_id]
        k_res = jax.random.fold_in(jax.random.wrap_key_data(keys[i]), 0)
        w0 = esn.reservoir.draw_raw_reservoir(
            jax.random.fold_in(k_res, int(row["reservoir_redraws"])), int(r.n_units),
            float(r.connectivity), s.n_pad)
        rho = np.abs(np.linalg.eigvals(np.asarray(w0))).max()
        np.testing.assert_allclose(row["raw_spectral_radius"], rho, rtol=1e-9)


def _narma(*overrides):
    from esnsweep.runtime import config

    return config.validate(config.compose([
        "sweep=benchmarks/narma10", "grid.n_units=[40]", "grid.connectivity=[0.1]",
        "grid.spectral_radius=[0.9]", "grid.leak_rate=[1.0]", "grid.input_scaling=[0.5]",
        "grid.replicates=3", "task.washout=50", "task.train=200", "task.test=100",
        "task.length=351", *overrides]))


def test_saved_programs_give_the_plain_jits_bits_and_skip_tracing(cfg_factory, tmp_path,
                                                                  monkeypatch):
    monkeypatch.setenv("ESNSWEEP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(engine, "_programs", {})
    cfgs = [cfg_factory("grid.n_units=[6,12]", "grid.replicates=2"),  # the papers' loop
            cfg_factory("grid.pairing=common", "grid.n_units=[8]", "grid.replicates=2"),
            _narma("esn.matrix=dense"), _narma("esn.matrix=sparse")]  # sequences, both formats

    def rows(cfg):
        return _engine(cfg).run(grid.build(cfg.grid, cfg.seed))

    exported = [rows(cfg) for cfg in cfgs]  # traced, exported, saved
    saved = sorted((tmp_path / "cache" / "programs").glob("*.jaxexport"))
    assert len(saved) == 5  # padded sizes 8 and 12; 8 with radii; NARMA dense and sparse
    with monkeypatch.context() as m:  # jit of the traced function, as before programs were kept
        m.setattr(engine, "_programs", {})
        m.setattr(engine, "compiled_runner", lambda s, micro, calls, rec, args, slots=0:
                  engine.batched_runner(s, micro, calls, rec, slots))
        plain = [rows(cfg) for cfg in cfgs]
    for a, b in zip(exported, plain):
        pd.testing.assert_frame_equal(a, b, check_exact=True)

    def untraced(*args):
        raise AssertionError("a saved program was traced again")

    with monkeypatch.context() as m:  # a new process: loaded, not traced
        m.setattr(engine, "_programs", {})
        m.setattr(engine, "batched_runner", untraced)
        loaded = [rows(cfg) for cfg in cfgs]
    for a, b in zip(exported, loaded):
        pd.testing.assert_frame_equal(a, b, check_exact=True)

    for path in saved:  # damaged files are traced again and replaced
        path.write_bytes(path.read_bytes()[:100])
    monkeypatch.setattr(engine, "_programs", {})
    again = [rows(cfg) for cfg in cfgs]
    for a, b in zip(exported, again):
        pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert all(path.stat().st_size > 100 for path in saved)


def _ladder_rows(cfg):
    rows = _engine(cfg).run(grid.build(cfg.grid, cfg.seed))
    return rows.sort_values([*grid.AXES, "replicate"]).reset_index(drop=True)


def test_a_ridge_value_is_the_same_alone_and_in_a_ladder(cfg_factory):
    """Rows that differ only in ridge share one harvest (a loop over the ladder, its trip
    count data): a value's row is bit for bit the row it has swept alone, whatever the
    ladder's length, order or the chunks that split it; for the papers' loop and for the
    data task alike."""
    ladders = {
        "loop": lambda *o: cfg_factory("esn.readout=ridge", "grid.n_units=[10,12]",
                                       "grid.feedback_range=[0.05]", "grid.replicates=3",
                                       "grid.pairing=common", *o),
        "sequences": lambda *o: _narma("grid.pairing=common", "grid.leak_rate=[0.5,1.0]", *o),
    }
    for layout, make in ladders.items():
        alone = _ladder_rows(make("grid.ridge=[1e-4]"))
        ladder = make("grid.ridge=[1e-8,1e-4,1.0]")
        rows = _ladder_rows(ladder)
        reverse = _ladder_rows(make("grid.ridge=[1.0,1e-6,1e-4,1e-8]"))
        mine = rows[rows["ridge"] == 1e-4].reset_index(drop=True)
        assert len(mine) == len(alone) and (rows["status"] == "ok").all(), layout
        for column in ("raw_spectral_radius", "train_nrmse", "nrmse", "max_abs_w_out"):
            np.testing.assert_array_equal(mine[column], alone[column], err_msg=layout)
            for r in (1e-8, 1e-4, 1.0):
                np.testing.assert_array_equal(rows.loc[rows.ridge == r, column],
                                              reverse.loc[reverse.ridge == r, column],
                                              err_msg=layout)
        assert rows.groupby("ridge")["nrmse"].median().nunique() == 3  # the ridge matters
        # A chunk of any size splits harvests between calls: the same bits.
        table = grid.build(ladder.grid, ladder.seed).sample(frac=1.0, random_state=4)
        eng = _engine(ladder)
        pieces = pd.concat([eng.run(table.iloc[i : i + 5]) for i in range(0, len(table), 5)])
        pieces = pieces.sort_values([*grid.AXES, "replicate"]).reset_index(drop=True)
        for column in ("nrmse", "train_nrmse", "max_abs_w_out"):
            np.testing.assert_array_equal(pieces[column], rows[column], err_msg=layout)


def test_ladder_groups_and_the_independent_streams_of_ridge_values(cfg_factory):
    """Under independent pairing a network's ridge values share its stream (one reservoir,
    one harvest) and nothing else does; ladder_groups puts each row in its harvest's slot."""
    cfg = _narma("grid.ridge=[1e-6,1e-2]", "grid.leak_rate=[0.5,1.0]", "grid.replicates=2")
    table = grid.build(cfg.grid, cfg.seed)
    key = [c for c in engine.HARVEST_COLUMNS if c != "rng_stream"]
    per_stream = table.groupby("rng_stream")
    assert (per_stream["ridge"].nunique() == 2).all()
    assert (per_stream[key].nunique() == 1).all().all()
    harvests = table.groupby([*key, "replicate"])["rng_stream"]
    assert harvests.nunique().eq(1).all() and table["rng_stream"].nunique() == harvests.ngroups
    first, ridges, counts, group, slot = engine.ladder_groups(table, 2)
    assert len(first) == 4 and (counts == 2).all()
    np.testing.assert_array_equal(ridges[group, slot], table["ridge"])
    rows = _engine(cfg).run(table)
    assert rows.groupby("rng_stream")["raw_spectral_radius"].nunique().eq(1).all()
    small = engine.ladder_groups(table, 1)  # more values than slots: split in order
    assert len(small[0]) == 8 and (small[2] == 1).all() and (small[4] == 0).all()
