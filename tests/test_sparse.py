"""Sparse reservoirs: the same matrix as the dense draw, the same results to rounding, the
spectral radius of large reservoirs (restarted Arnoldi) against LAPACK, a row that outgrows
its width run dense, and the cost rule of ``esn.matrix=auto``."""

import jax
import numpy as np
import pytest

from esnsweep.core import engine, grid, reservoir, settings
from esnsweep.runtime import config, studies


def test_sparse_draw_is_the_dense_draw():
    keys = jax.random.split(jax.random.PRNGKey(5), 3)
    for key, (n, c, n_pad) in zip(keys, [(37, 0.2, 40), (300, 0.03, 320), (130, 0.5, 192)]):
        width = settings.row_width(n, c)
        sparse, over = reservoir.draw_raw_sparse(key, n, c, n_pad, width)
        dense = reservoir.draw_raw_reservoir(key, n, c, n_pad)
        assert not bool(over)
        np.testing.assert_array_equal(np.asarray(reservoir.densify(sparse, n_pad)),
                                      np.asarray(dense))
        x = np.random.default_rng(0).normal(size=n_pad)
        np.testing.assert_allclose(np.asarray(reservoir.matvec(sparse, x)),
                                   np.asarray(dense) @ x, rtol=1e-12, atol=1e-12)


def test_a_row_beyond_its_width_is_reported():
    key = jax.random.PRNGKey(1)
    _, over = reservoir.draw_raw_sparse(key, 64, 0.5, 64, 8)
    assert bool(over)


@pytest.mark.parametrize("n,c", [(300, 0.1), (500, 0.02), (700, 0.01)])
def test_large_reservoir_radius_against_lapack_dense_and_sparse(n, c):
    """Above KRYLOV_ABOVE units the radius comes from restarted Arnoldi, on the matrix as
    stored; both forms agree with numpy.linalg.eigvals to 1e-8."""
    n_pad = settings.padded_size(n)
    assert n_pad > reservoir.KRYLOV_ABOVE
    keys = jax.random.split(jax.random.PRNGKey(n), 4)
    width = settings.row_width(n, c)
    dense = jax.jit(jax.vmap(lambda k: reservoir.draw_reservoir(k, n, c, n_pad, 32, 10)))
    sparse = jax.jit(jax.vmap(lambda k: reservoir.draw_reservoir(k, n, c, n_pad, 32, 10,
                                                                 width)))
    w0, rho_dense, _, _ = (np.asarray(a) for a in dense(keys))
    _, rho_sparse, _, over = sparse(keys)
    assert not np.asarray(over).any()
    truth = np.abs(np.linalg.eigvals(w0[:, :n, :n])).max(axis=1)
    np.testing.assert_allclose(rho_dense, truth, rtol=1e-8)
    np.testing.assert_allclose(np.asarray(rho_sparse), truth, rtol=1e-8)


def test_arnoldi_in_blocks_is_one_loop_over_the_whole_basis():
    """The Arnoldi steps in loops over the rows they need give the one loop's Q and H (to
    rounding), and the Arnoldi relation W Q[:m]^T = Q^T H holds."""
    n, n_pad, m = 300, 320, 60
    w, _ = reservoir.draw_raw_sparse(jax.random.PRNGKey(3), n, 0.05, n_pad,
                                     settings.row_width(n, 0.05))
    start = np.where(np.arange(n_pad) < n, reservoir._ritz_start(n_pad, 1)[:, 0], 0.0)

    def run(blocks):
        return (np.asarray(a) for a in jax.jit(lambda w: reservoir._arnoldi(
            lambda v: reservoir.matvec(w, v), start, m, blocks))(w))

    q1, h1 = run(1)
    for blocks in (reservoir.ARNOLDI_BLOCKS, 7):
        q, h = run(blocks)
        np.testing.assert_allclose(h, h1, rtol=0, atol=1e-12)
        np.testing.assert_allclose(q, q1, rtol=0, atol=1e-12)
    dense = np.asarray(reservoir.densify(w, n_pad))
    np.testing.assert_allclose(dense @ q[:m].T, q.T @ h, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q @ q.T, np.eye(m + 1), rtol=0, atol=1e-12)


def _engine(*overrides):
    cfg = config.validate(config.compose([
        "sweep=benchmarks/narma10", "grid.n_units=[300]", "grid.connectivity=[0.05]",
        "grid.spectral_radius=[0.9]", "grid.leak_rate=[1.0]", "grid.input_scaling=[0.5]",
        "grid.replicates=3", "task.washout=100", "task.train=400", "task.test=200",
        "task.length=701", *overrides]))
    return engine.Engine(cfg, studies.task_data(cfg)), grid.build(cfg.grid, cfg.seed)


@pytest.fixture(scope="module")
def dense_rows():
    eng, table = _engine("esn.matrix=dense")
    return eng.run(table)


def test_sparse_rows_equal_dense_rows_to_rounding(dense_rows):
    eng, table = _engine("esn.matrix=sparse")
    sparse = eng.run(table)
    assert (sparse["reservoir_matrix"] == "sparse").all()
    assert (sparse["sparse_row_width"] == settings.row_width(300, 0.05)).all()
    assert (dense_rows["reservoir_matrix"] == "dense").all()
    assert (dense_rows["sparse_row_width"] == 0).all()
    assert (sparse["status"] == "ok").all()
    np.testing.assert_allclose(sparse["raw_spectral_radius"], dense_rows["raw_spectral_radius"],
                               rtol=1e-9)
    # Two arithmetics (a gathered row product against a dense one) differ in their rounding;
    # the readout turns a relative perturbation of eps in its normal equations into at most
    # eps * cond(A) in the weights, and so in an error, to first order. 1 - r2 is the mean
    # NMSE (about nrmse^2): twice that relative bound. A fixed 1e-9 failed on AVX-512 CPUs,
    # where r2 near 0 (1 - r2 = 0.97) magnifies the same difference 60-fold.
    bound = np.finfo(np.float64).eps * np.array(
        [_normal_equations_condition(row) for _, row in dense_rows.iterrows()])
    for column, scale in (("nrmse", 1.0), ("train_nrmse", 1.0)):
        assert (np.abs(sparse[column] / dense_rows[column] - 1) <= scale * bound).all(), column
    assert (np.abs((1 - sparse["r2"]) / (1 - dense_rows["r2"]) - 1) <= 2 * bound).all()


def _normal_equations_condition(row) -> float:
    """cond(A) of a row's ridge readout, A = X^T X + ridge I with X its training states and
    an intercept column (the NumPy replay of the rebuilt network)."""
    from esnsweep.core.taskdata import TRAIN
    from esnsweep.runtime import rebuilding

    net = rebuilding.rebuild(row)
    states = rebuilding.replay(net)["states"].reshape(-1, net.W.shape[0])
    x = np.hstack([states[net.data.rows(TRAIN)], np.ones((len(net.data.rows(TRAIN)), 1))])
    return float(np.linalg.cond(x.T @ x + row["ridge"] * np.eye(x.shape[1])))


def test_sparse_rows_do_not_depend_on_the_batch():
    eng, table = _engine("esn.matrix=sparse")
    one = eng.run(table)
    eng2, _ = _engine("esn.matrix=sparse", "batch_size=64")
    shuffled = table.sample(frac=1.0, random_state=3)
    other = eng2.run(shuffled).set_index("network_id").loc[one["network_id"]].reset_index()
    for column in ("raw_spectral_radius", "nrmse", "max_abs_w_out"):
        np.testing.assert_array_equal(one[column].to_numpy(), other[column].to_numpy())


def test_an_overflowing_network_runs_dense(dense_rows, monkeypatch):
    """A width too narrow for the rows (forced here: 8 for about 15 non-zeros a row): every
    network overflows and is run again dense, bit for bit the dense result."""
    monkeypatch.setattr(settings, "row_width", lambda n, c: 8)
    eng, table = _engine("esn.matrix=sparse")
    rows = eng.run(table)
    assert (rows["reservoir_matrix"] == "dense").all()
    for column in ("raw_spectral_radius", "nrmse"):
        np.testing.assert_array_equal(rows[column].to_numpy(), dense_rows[column].to_numpy())


def test_auto_keeps_small_and_dense_reservoirs_dense_and_makes_large_sparse_ones_sparse():
    assert settings.matrix_width("auto", 100, 0.1) == 0  # the papers' sizes
    assert settings.matrix_width("auto", 1000, 0.5) == 0
    assert settings.matrix_width("auto", 1000, 0.01) == settings.row_width(1000, 0.01)
    assert settings.matrix_width("dense", 2000, 0.01) == 0
    assert settings.matrix_width("sparse", 50, 0.5) == settings.row_width(50, 0.5)


def test_a_sparse_row_rebuilds_to_its_dense_matrix(dense_rows):
    import esnsweep

    eng, table = _engine("esn.matrix=sparse")
    row = eng.run(table.iloc[:1]).iloc[0]
    net = esnsweep.rebuild(row)
    ref = esnsweep.rebuild(dense_rows[dense_rows["network_id"] == row["network_id"]].iloc[0])
    assert net.W.shape == (300, 300)
    np.testing.assert_allclose(net.W, ref.W, rtol=1e-12, atol=0)
    assert (net.W != 0).mean() == pytest.approx(0.05, abs=0.01)


def test_a_rerun_line_names_the_matrix_only_where_auto_would_pick_another():
    from esnsweep.report import rerun

    eng, table = _engine("esn.matrix=sparse")
    row = eng.run(table.iloc[:1]).iloc[0]
    base = rerun.sweep_values(row["sweep_name"])
    line = rerun.rerun_line(row, base)
    assert "esn.matrix=sparse" in line  # auto keeps 300 units at c = 0.05 dense
    dense = {**row.to_dict(), "reservoir_matrix": "dense", "sparse_row_width": 0}
    assert "esn.matrix" not in rerun.rerun_line(dense, base)
