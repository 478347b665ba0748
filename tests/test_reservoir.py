import jax
import numpy as np
import pytest

from esnsweep.core import reservoir


def _raw(n, c, n_pad, count=200, seed=0):
    keys = jax.random.split(jax.random.PRNGKey(seed), count)
    return jax.jit(jax.vmap(lambda k: reservoir.draw_raw_reservoir(k, n, c, n_pad)))(keys)


@pytest.mark.parametrize("n,c", [(10, 0.1), (10, 0.9), (20, 0.2), (50, 0.9), (100, 0.05)])
def test_spectral_radius_matches_lapack(n, c):
    w = _raw(n, c, n, count=100)
    rho = np.asarray(jax.jit(jax.vmap(lambda a: reservoir.spectral_radius(a, 32)))(w))
    ref = np.abs(np.linalg.eigvals(np.asarray(w))).max(axis=1)
    live = ref > 1e-10
    np.testing.assert_array_less(np.abs(rho[live] - ref[live]) / ref[live], 1e-6)
    assert np.all(rho[~live] < reservoir.DEGENERATE_RADIUS)


def _radius(w, squarings=32):
    return np.asarray(jax.jit(jax.vmap(lambda a: reservoir.spectral_radius(a, squarings)))(w))


def test_gelfand_fallback_when_ritz_cannot_converge():
    """A 12-cycle has 12 eigenvalues of equal modulus: no 8-dimensional subspace is invariant,
    so no Ritz pair converges and the Gelfand value (to 32 squarings) is used."""
    n = 20
    perm = np.zeros((n, n))
    for i in range(12):
        perm[(i + 1) % 12, i] = 0.7
    perm[12:, 12:] = np.diag(np.linspace(0.1, 0.5, n - 12))
    rho = _radius(perm[None])[0]
    assert abs(rho / 0.7 - 1) < 1e-8
    # Ten squarings alone would leave Gelfand's bias log(12) / 2 / 2^10 ~ 1e-3.
    assert abs(_radius(perm[None], squarings=10)[0] / 0.7 - 1) > 1e-4


def test_nilpotent_and_padded_radius():
    upper = np.triu(np.random.default_rng(0).uniform(-1, 1, (15, 15)), 1)
    assert _radius(upper[None])[0] == 0.0
    a = np.asarray(_raw(13, 0.5, 13, count=20))
    padded = np.zeros((20, 32, 32))
    padded[:, :13, :13] = a
    np.testing.assert_allclose(_radius(padded), _radius(a), rtol=1e-12)


@pytest.mark.parametrize("c", [0.1, 0.5, 0.9])
def test_density(c):
    w = np.asarray(_raw(40, c, 40, count=50))
    assert np.mean(w != 0) == pytest.approx(c, abs=0.01)
    nz = w[w != 0]
    assert nz.min() >= -1 and nz.max() <= 1 and abs(nz.mean()) < 0.02


def test_weights_do_not_depend_on_padding():
    key = jax.random.PRNGKey(7)
    a = reservoir.draw_raw_reservoir(key, 13, 0.5, 13)
    b = reservoir.draw_raw_reservoir(key, 13, 0.5, 32)
    np.testing.assert_array_equal(np.asarray(b)[:13, :13], np.asarray(a))
    assert not np.asarray(b)[13:].any() and not np.asarray(b)[:, 13:].any()
    f = reservoir.draw_dense(key, 13, 3, 16)
    np.testing.assert_array_equal(np.asarray(f)[:13], np.asarray(reservoir.draw_dense(key, 13, 3, 13)))


def test_nilpotent_reservoirs_are_redrawn_and_counted():
    keys = jax.random.split(jax.random.PRNGKey(3), 64)
    draw = jax.jit(jax.vmap(lambda k: reservoir.draw_reservoir(k, 4, 0.15, 4, 32, 100)))
    w0, rho, redraws, _ = (np.asarray(a) for a in draw(keys))
    assert redraws.max() > 0  # tiny sparse matrices are often nilpotent
    assert np.all(rho >= reservoir.DEGENERATE_RADIUS)
    ref = np.abs(np.linalg.eigvals(w0)).max(axis=1)
    np.testing.assert_allclose(rho, ref, rtol=1e-6)
    none = jax.jit(jax.vmap(lambda k: reservoir.draw_reservoir(k, 4, 0.15, 4, 32, 0)))
    _, rho0, r0, _ = (np.asarray(a) for a in none(keys))
    assert r0.max() == 0 and np.any(rho0 < reservoir.DEGENERATE_RADIUS)
