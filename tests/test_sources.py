"""The benchmark sources against independent NumPy / SciPy implementations and the
published statistics where one exists; deterministic by seed."""

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.integrate import solve_ivp

from esnsweep.runtime.config import CONFIG_DIR
from esnsweep.studies.series import sources

PARAMS = OmegaConf.to_container(OmegaConf.load(CONFIG_DIR / "task" / "series.yaml"))


def test_every_source_is_deterministic_by_seed():
    for name in sources.SOURCES:
        a = sources.generate(name, PARAMS[name], 300, seed=3)
        b = sources.generate(name, PARAMS[name], 300, seed=3)
        c = sources.generate(name, PARAMS[name], 300, seed=4)
        np.testing.assert_array_equal(a[0], b[0])
        if name != "mso":  # the only one without randomness
            assert not np.array_equal(a[0], c[0]), name


def test_mackey_glass_against_scipy_by_the_method_of_steps():
    """An independent integration: SciPy's DOP853 interval by interval of tau, the delayed
    term from the previous interval's dense output (the method of steps)."""
    p = {**PARAMS["mackey_glass"], "transient": 0.0}
    x, _, _ = sources.mackey_glass(p, 200, np.random.default_rng(0))
    x0 = 1.2 + 0.2 * np.random.default_rng(0).uniform(-1.0, 1.0)  # the same history
    tau, beta, gamma, n = p["tau"], p["beta"], p["gamma"], p["power"]
    history = lambda t: x0  # noqa: E731
    t0, state, pieces = 0.0, x0, []
    while t0 < 200:
        past = history

        def f(t, y, past=past):
            d = past(t - tau)
            return [beta * d / (1 + d**n) - gamma * y[0]]

        sol = solve_ivp(f, (t0, t0 + tau), [state], method="DOP853", rtol=1e-12, atol=1e-14,
                        dense_output=True)
        pieces.append(sol)
        prev, start = sol.sol, t0

        def history(t, prev=prev, start=start, old=past):
            return float(prev(t)[0]) if t >= start else old(t)

        t0, state = t0 + tau, float(sol.y[0, -1])
    times = np.arange(1, 201) * p["sample"]
    ref = np.array([history(t) for t in times])
    np.testing.assert_allclose(x[:, 0], ref, atol=1e-7)
    # The tau = 17 attractor's range (Mackey & Glass 1977, Fig. 2; Farmer 1982).
    long, _, _ = sources.mackey_glass(PARAMS["mackey_glass"], 2000, np.random.default_rng(1))
    assert 0.2 < long.min() < 0.5 and 1.2 < long.max() < 1.45


def test_narma_against_its_recursion_written_apart():
    p = PARAMS["narma"]
    u, y, info = sources.narma(p, 2000, np.random.default_rng(5))
    assert info["redraws"] == 0 and u.min() >= 0 and u.max() <= 0.5
    uu = np.concatenate([np.zeros(0), u[:, 0]])
    # y(t+1) = 0.3 y(t) + 0.05 y(t) sum_{i=0..9} y(t-i) + 1.5 u(t-9) u(t) + 0.1 on the
    # returned input; the generator's first ten inputs are the recursion's warm-up.
    full_u, _, _ = sources.narma({**p}, 2000, np.random.default_rng(5))
    assert np.array_equal(full_u, u)
    rng = np.random.default_rng(5)
    raw = rng.uniform(p["input_low"], p["input_high"], 2000 + 10)
    yy = np.zeros(len(raw) + 1)
    for t in range(9, len(raw)):
        yy[t + 1] = 0.3 * yy[t] + 0.05 * yy[t] * np.sum(yy[t - 9 : t + 1]) + \
            1.5 * raw[t - 9] * raw[t] + 0.1
    np.testing.assert_array_equal(raw[10:], uu)
    np.testing.assert_allclose(y[:, 0], yy[11:], rtol=1e-13)
    # A divergent recursion is redrawn: a larger gain blows up for most draws.
    with pytest.raises(ValueError, match="diverged"):
        sources.narma({**p, "gamma": 50.0, "max_redraws": 2}, 500, np.random.default_rng(0))


def test_lorenz_against_scipy_and_its_published_statistics():
    p = PARAMS["lorenz"]
    v, _, info = sources.lorenz(p, 20000, np.random.default_rng(2))
    f = lambda t, s: [p["sigma"] * (s[1] - s[0]), s[0] * (p["rho"] - s[2]) - s[1],  # noqa
                      s[0] * s[1] - p["beta"] * s[2]]
    sol = solve_ivp(f, (0, 50 * p["dt"]), v[0], method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.arange(1, 51) * p["dt"])
    np.testing.assert_allclose(sol.y.T, v[1:51], atol=1e-4)  # RK4's error at h = 0.005
    # The attractor's time average of z is about 23.5 (Sparrow 1982), x and y average 0.
    assert abs(v[:, 2].mean() - 23.55) < 0.5 and abs(v[:, 0].mean()) < 1.0
    # The largest Lyapunov exponent 0.906 (Sprott 2003), by two trajectories renormalised
    # every sample (an independent RK4 on the same step).
    h = p["dt"] / p["substeps"]

    def rk4(s):
        k1 = np.array(f(0, s))
        k2 = np.array(f(0, s + h / 2 * k1))
        k3 = np.array(f(0, s + h / 2 * k2))
        k4 = np.array(f(0, s + h * k3))
        return s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    a, b, total, d0 = v[0].copy(), v[0] + 1e-8, 0.0, 1e-8
    steps = 5000
    for _ in range(steps):
        for _ in range(p["substeps"]):
            a, b = rk4(a), rk4(b)
        d = np.linalg.norm(b - a)
        total += np.log(d / d0)
        b = a + (b - a) * d0 / d
    assert abs(total / (steps * p["dt"]) - p["lyapunov_exponent"]) < 0.1
    assert abs(info["lyapunov_time"] - 1 / (0.906 * p["dt"])) < 1e-9


def test_henon_against_its_map_and_its_lyapunov_exponent():
    p = PARAMS["henon"]
    v, _, info = sources.henon(p, 5000, np.random.default_rng(7))
    x, y = v[:-1, 0], v[:-1, 1]
    np.testing.assert_allclose(v[1:, 0], 1 - p["a"] * x**2 + y, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(v[1:, 1], p["b"] * x, rtol=1e-14, atol=1e-15)
    # Lyapunov exponent 0.419 per step (Sprott 2003), from the Jacobian along the orbit.
    w, total = np.array([1.0, 0.0]), 0.0
    for xn in v[:, 0]:
        w = np.array([[-2 * p["a"] * xn, 1.0], [p["b"], 0.0]]) @ w
        norm = np.linalg.norm(w)
        total += np.log(norm)
        w /= norm
    assert abs(total / len(v) - 0.419) < 0.02
    assert abs(info["lyapunov_time"] - 1 / p["lyapunov_exponent"]) < 1e-12


def test_mso_memory_and_waveforms_are_what_they_say():
    m, _, _ = sources.mso(PARAMS["mso"], 100, None)
    n = np.arange(1, 101)
    ref = sum(np.sin(a * n) for a in PARAMS["mso"]["frequencies"][: PARAMS["mso"]["count"]])
    np.testing.assert_allclose(m[:, 0], ref, rtol=1e-14, atol=1e-14)
    u, d, info = sources.memory(PARAMS["memory"], 5000, np.random.default_rng(0))
    k = PARAMS["memory"]["max_delay"]
    assert info["memory"] and d.shape == (5000, k) and np.abs(u).max() <= 0.8
    np.testing.assert_array_equal(d[k:, 6], u[k - 7 : -7, 0])  # delay 7
    assert abs(u.var() - 0.8**2 / 3) < 0.01  # U[-0.8, 0.8]
    x, labels, info = sources.waveforms({**PARAMS["waveforms"], "noise": 0.0}, 0,
                                        np.random.default_rng(0))
    assert x.shape == (400, 60, 1) and set(labels) == {0, 1, 2, 3}
    square = x[labels == 1]
    assert np.all(np.isin(square, [-1.0, 1.0]))  # noise-free square waves
    assert info["classes"] == ["sine", "square", "triangle", "sawtooth"]
