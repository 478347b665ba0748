"""The JAX core against the NumPy oracle (tests/reference.py), network by network."""

import numpy as np
import pytest
import reference

import esnsweep
from esnsweep.core import engine
from esnsweep.runtime import studies


def _engine(cfg, **kw):
    """The engine of a validated config, on its study's sequences."""
    return engine.Engine(cfg, studies.task_data(cfg), **kw)


def _rows(cfg):
    eng = _engine(cfg)
    from esnsweep.core import grid

    return eng, eng.run(grid.build(cfg.grid))


@pytest.mark.parametrize(
    "overrides",
    [
        ("task.scheme=task_rel", "grid.feedback_range=[1e-15,0.05,1.0]"),
        ("task.scheme=joint_abs", "grid.feedback_range=[0.01,1.0]", "grid.n_units=[7,13]"),
        ("task.scheme=task_abs", "grid.feedback_range=[0.1]", "esn.readout=ridge",
         "grid.ridge=1e-6"),
        ("task.scheme=joint_rel", "grid.feedback_range=[0.5]", "grid.noise_level=[1e-3]"),
        # The axes added later, together: a leak, an input bias and a swept ridge.
        ("task.scheme=task_rel", "grid.feedback_range=[0.05]", "esn.readout=ridge",
         "grid.ridge=[1e-8,1e-4]", "grid.leak_rate=[0.3,1.0]", "grid.input_bias=[0.5]"),
    ],
)
def test_engine_matches_numpy_reference(cfg_factory, overrides):
    cfg = cfg_factory("grid.spectral_radius=[0.5,0.9]", "grid.replicates=2",
                      "grid.connectivity=[0.5]", *overrides)
    _, rows = _rows(cfg)
    assert set(rows["status"]) <= {"ok", "diverged"} and (rows["status"] == "ok").sum() >= 4
    compared = 0
    for _, row in rows.iterrows():
        net = esnsweep.rebuild(row)
        ridge = float(row["ridge"]) if row["readout"] == "ridge" else 0.0
        ref = reference.run(net, ridge=ridge)
        # Teacher-forced part: the states the readout was trained on.
        M = ref["states"][net.washout:]
        np.testing.assert_allclose(net.states, M, rtol=1e-9, atol=1e-12 * np.abs(M).max())
        # Readout: the fits agree to 1e-6 of the teacher's scale, also for the ill-conditioned
        # state matrices of the linear regime (cond ~ 1e13 at r = 1e-15).
        T = net.teacher[net.washout + 1 : net.washout + net.sampling + 1]
        fit_engine = M @ net.W_out.T
        fit_ref = M @ ref["W_out"].T
        assert np.abs(fit_engine - fit_ref).max() <= 1e-6 * np.abs(T).max()
        # NRMSE is in units of the teacher's std, so this is a 1e-6 relative agreement of the fit.
        assert abs(row["train_nrmse"] - ref["train_nrmse"]) <= 1e-6 * (1 + ref["train_nrmse"])
        # The free run: the oracle's loop from the engine's last state with the (rebuilt)
        # engine readout reproduces the engine's NRMSE. The tolerance is what the pipeline
        # itself does when the states it is trained and started on carry random 1e-14
        # relative errors (a hundred times rounding): tight where the fit is well-conditioned
        # and the run stable, loose where cond(M) ~ 1e13 (linear regime: the readout is
        # determined only to eps * cond) or the run is chaotic.
        start, t = net.washout + net.sampling, net.test
        d_test = net.teacher[start + 1 : start + t + 1]
        rng = np.random.default_rng(int(row["network_id"]))

        def nrmse_with(w_out, x):
            with np.errstate(all="ignore"):
                ys = reference.free_run(net.W, net.W_fb, net.W_in, w_out, x, net.inputs,
                                        start, t, net.leak_rate, net.W_bias)
                return reference.nrmse_sum(ys, d_test)

        def jitter(a):
            return a * (1 + 1e-14 * rng.standard_normal(a.shape))

        mine = nrmse_with(net.W_out, net.states[-1])
        sensitivity = max(abs(nrmse_with(reference.readout(jitter(M), T, ridge),
                                         jitter(net.states[-1])) - mine) for _ in range(3))
        engine_finite = bool(np.isfinite(row["nrmse"]) and row["nrmse"] <= 1e30)
        oracle_finite = bool(np.isfinite(mine) and mine <= 1e30)
        # A run stays finite in both or in neither; every one that stays finite is compared.
        assert engine_finite == oracle_finite, (row["network_id"], row["nrmse"], mine)
        if engine_finite:
            assert abs(row["nrmse"] - mine) <= 1e-6 * (1 + mine) + 10 * sensitivity
            compared += 1
    assert compared == (rows["status"] == "ok").sum() >= 4


def test_spectral_radius_and_shapes_of_rebuilt_network(cfg_factory):
    cfg = cfg_factory("grid.n_units=[9]", "grid.spectral_radius=[0.7]", "grid.feedback_range=[0.3]",
                      "grid.replicates=3", "task.scheme=joint_abs")
    _, rows = _rows(cfg)
    for _, row in rows.iterrows():
        net = esnsweep.rebuild(row)
        assert net.W.shape == (9, 9) and net.W_fb.shape == (9, 3) and net.W_in.shape == (9, 0)
        assert net.W_out.shape == (3, 9)
        assert np.abs(np.linalg.eigvals(net.W)).max() == pytest.approx(0.7, rel=1e-6)
        assert np.abs(net.W_fb).max() <= 0.3
        assert row["raw_spectral_radius"] == pytest.approx(
            np.abs(np.linalg.eigvals(net.W / 0.7 * row["raw_spectral_radius"])).max(), rel=1e-6)


def test_rebuild_uses_the_recorded_draw_and_radius(cfg_factory):
    """A row rebuilds from its own raw radius and redraw count, not a fresh estimate, so a
    change of the radius estimator cannot change an already published network."""
    cfg = cfg_factory("grid.n_units=[9]", "grid.spectral_radius=[0.7]", "grid.replicates=2")
    _, rows = _rows(cfg)
    row = rows.iloc[0].to_dict()
    net = esnsweep.rebuild(row)
    doubled = esnsweep.rebuild({**row, "raw_spectral_radius": 2 * row["raw_spectral_radius"]})
    np.testing.assert_allclose(doubled.W, net.W / 2, rtol=1e-15)
    assert net.raw_spectral_radius == row["raw_spectral_radius"]


def test_float32_dynamics_close_to_float64(cfg_factory):
    base = ("grid.feedback_range=[0.01]", "grid.spectral_radius=[0.8]", "grid.replicates=4")
    _, r64 = _rows(cfg_factory(*base))
    _, r32 = _rows(cfg_factory(*base, "esn.dtype=float32"))
    np.testing.assert_allclose(r32["train_nrmse"], r64["train_nrmse"], rtol=0.05)
    assert list(r32["status"]) == list(r64["status"])


def test_divergence_is_a_status_not_a_crash(cfg_factory):
    # Raw pixel targets with strong feedback on a critical reservoir: outputs wander far off;
    # whatever happens, every network gets a row and a status.
    cfg = cfg_factory("task.scheme=task_abs", "task.normalisation=raw", "grid.feedback_range=[1e-3]",
                      "grid.spectral_radius=[1.0]", "grid.n_units=[20]", "grid.replicates=6")
    eng, rows = _rows(cfg)
    assert len(rows) == 6 and set(rows["status"]) <= {"ok", "diverged"}
    # The status says what the metrics are: ok = finite and at most 1e30, else diverged.
    finite = np.isfinite(rows["nrmse"]) & (rows["nrmse"].abs() <= 1e30)
    assert ((rows["status"] == "ok") == finite).all() and rows["nrmse"].max() > 10
    # Non-finite or > 1e30 metrics are flagged, not raised: feed the row builder such values.
    a = np.asarray
    r = engine.esn.Result(
        raw_radius=a([1.0, 1.0, 1e-12]), redraws=a([0, 0, 100]), readout_rank=a([20, 20, 20]),
        max_abs_w_out=a([1.0, 1e20, 1.0]), train_nrmse=a([0.1, 0.1, 0.1]),
        nrmse=a([np.inf, 1e31, 0.5]), nrmse_mean=a([np.inf, 1e31, 0.3]),
        nrmse_pooled=a([1.0, 1.0, 0.4]), nrmse_aligned=a([1.0, 1.0, 0.4]),
        nmse_per_output=a([[np.nan, 1.0], [1e62, 1.0], [0.1, 0.2]]),
        amplitude_ratio=a([[1.0, 1.0]] * 3), saturation_fraction=a([0.0, 0.0, 0.0]),
        test_mse=a([1.0, 1.0, 0.1]), train_mse=a([0.1, 0.1, 0.1]),
        window_mse=np.zeros((3, 0)), recovery_steps=np.zeros((3, 0), dtype=np.int32),
        overflow=np.zeros(3, bool))
    out = eng._rows(rows.iloc[:3], r, eng.settings(20))
    assert list(out["status"]) == ["diverged", "diverged", "degenerate"]
    assert list(out["diverged"]) == [True, True, False]
