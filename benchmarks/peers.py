"""The peers esnsweep is compared with, each run its natural way on every core.

Every peer takes rebuilt networks (``esnsweep.rebuild``: the exact weights of a result row)
and returns, per network, its free-run and teacher-forced NRMSE (eq. 4, summed over
outputs). A pool of ``os.cpu_count()`` processes (joblib's loky, the pool ReservoirPy itself
depends on) spreads the networks over the cores; each process runs one thread (OpenBLAS and
XLA pinned), which for matrices this small is faster than threads inside one call.

    numpy        tests/reference.py: eigvals scaling, teacher forcing, pinv (gelsd), free run
    reservoirpy  ReservoirPy 0.4 nodes: Reservoir(W, Win=W_fb) fed u(n) = d(n-1), Ridge
                 (fit_bias=False) with the row's ridge, then ``step`` in the closed loop
    orc-docs     OpenReservoirComputing (JAX + Equinox) as its documentation shows it:
                 ``ESNForecaster(...)`` with the row's hyperparameters and ORC's *own*
                 random draw (normal values, sparse), ``train_ESNForecaster``, ``forecast``;
                 every call traced again (its methods are jitted per model)
    orc-jit      the careful user: one model built per reservoir size, our weights put into
                 it (``eqx.tree_at``; W dense) after scaling W by its eigvals radius as
                 ORC's own constructor does below 100 units, one ``eqx.filter_jit``
                 train+forecast function written once, float fields made arrays so that
                 one compiled program serves every network of a size
    orc-vmap     the same function under ``eqx.filter_vmap``: one call per grid cell
                 (its 20 replicates share their hyperparameters)

ORC's readout is ridge regression on the normal equations (``beta``, its default 8e-8,
below); esnsweep and the NumPy loop use pinv. The ORC runs on our weights are checked
against the NumPy oracle with the same ridge readout (``agreement``).
"""

from __future__ import annotations

import os
import time
import warnings

import numpy as np

ORC_BETA = 8e-8


def _scaled(net):
    """W rescaled by its eigvals-radius as a NumPy user would, and as ORC's constructor
    does below 100 units (dense ``eigvals``; above, its Arnoldi iteration costs more). The
    rebuilt W is scaled already, so the factor is 1 to rounding: computing it is the cost
    of the spectral scaling every peer pays, as the engine does for every network."""
    rho = np.abs(np.linalg.eigvals(net.W)).max()
    return net.W * (net.row["spectral_radius"] / rho) if rho > 0 else net.W


def _nrmse(y, d):
    return float(np.sqrt(np.sum(np.mean((d - y) ** 2, axis=0) / np.var(d, axis=0))))


def numpy_one(net) -> dict:
    import reference

    net_np = type(net)(**{**net.__dict__, "W": _scaled(net)})
    out = reference.run(net_np, ridge=float(net.row["ridge"]))
    return {"nrmse": out["nrmse"], "train_nrmse": out["train_nrmse"]}


def reservoirpy_one(net) -> dict:
    from reservoirpy.nodes import Reservoir, Ridge

    w, s, t = net.washout, net.sampling, net.test
    n = net.W.shape[0]
    res = Reservoir(W=_scaled(net), Win=net.W_fb, bias=np.zeros(n), input_dim=net.W_fb.shape[1])
    states = res.run(net.teacher[0 : w + s])  # u(n) = d(n-1) for n = 1..w+s
    readout = Ridge(ridge=float(net.row["ridge"]), fit_bias=False)
    targets = net.teacher[w + 1 : w + s + 1]
    readout.fit(states[w:], targets)
    y = readout.run(states[-1:]).reshape(-1)
    ys = []
    for _ in range(t):
        y = readout.step(res.step(y)).reshape(-1)
        ys.append(y)
    fit = readout.run(states[w:])
    return {"nrmse": _nrmse(np.array(ys), net.teacher[w + s + 1 : w + s + t + 1]),
            "train_nrmse": _nrmse(fit, targets)}


def _orc():
    import jax

    jax.config.update("jax_enable_x64", True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import orc
    return orc


def _orc_build(net, seed: int):
    orc = _orc()
    row = net.row
    with warnings.catch_warnings():  # "dense eigensolver below 100 units"
        warnings.simplefilter("ignore")
        return orc.forecaster.ESNForecaster(
            data_dim=net.W_fb.shape[1], res_dim=net.W.shape[0], leak_rate=1.0, bias=0.0,
            embedding_scaling=float(row["feedback_range"]),
            Wr_density=float(row["connectivity"]),
            Wr_spectral_radius=float(row["spectral_radius"]), seed=seed)


_TEMPLATES = {}


def _orc_model(net, own_draw: bool):
    """An ESNForecaster with the row's hyperparameters and ORC's own draw, or (the careful
    user) one model built once per shape whose weights are replaced by ours."""
    if own_draw:
        return _orc_build(net, int(net.row["network_id"]))
    import equinox as eqx
    import jax.numpy as jnp

    shape = net.W_fb.shape
    if shape not in _TEMPLATES:
        _TEMPLATES[shape] = _orc_build(net, 0)
    # W dense: ORC's sparse ops also take a dense matrix, at the study's connectivity
    # (0.1-0.9) dense is the faster choice, and it stacks for vmap.
    return eqx.tree_at(lambda m: (m.driver.wr, m.embedding.win), _TEMPLATES[shape],
                       (jnp.asarray(_scaled(net))[None], jnp.asarray(net.W_fb)[None]))


def _orc_sequences(net):
    w, s, t = net.washout, net.sampling, net.test
    return (net.teacher[0 : w + s], net.teacher[1 : w + s + 1],
            net.teacher[w + s + 1 : w + s + t + 1])


def orc_docs_one(net) -> dict:
    """ORC used as its documentation shows: build, train, forecast (own random draw)."""
    orc = _orc()
    train, target, d_test = _orc_sequences(net)
    model = _orc_model(net, own_draw=True)
    model, res_seq = orc.forecaster.train_ESNForecaster(
        model, train, target, spinup=net.washout, beta=ORC_BETA)
    # res_seq[-2] = x(washout + sampling); forecast's first row is its own readout.
    ys = np.asarray(model.forecast(net.test + 1, res_seq[-2]))[1:]
    fit = np.asarray(model.readout.batch_readout(res_seq[net.washout : -1]))
    return {"nrmse": _nrmse(ys, d_test), "train_nrmse": _nrmse(fit, target[net.washout :])}


_FIT_FORECAST = {}


def _fit_forecast(washout: int, test: int):
    """The careful user's one jitted train+forecast (cached per phase lengths)."""
    if (washout, test) not in _FIT_FORECAST:
        import equinox as eqx

        orc = _orc()

        def fit_forecast(model, train, target):
            model, res_seq = orc.forecaster.train_ESNForecaster(
                model, train, target, spinup=washout, beta=ORC_BETA)
            ys = model.forecast(test + 1, res_seq[-2])[1:]
            return ys, model.readout.batch_readout(res_seq[washout:-1])

        _FIT_FORECAST[(washout, test)] = (eqx.filter_jit(fit_forecast),
                                          eqx.filter_jit(eqx.filter_vmap(
            fit_forecast, in_axes=(eqx.if_array(0), None, None))))
    return _FIT_FORECAST[(washout, test)]


def _traceable(model):
    """Float fields as arrays, so a new spectral radius or density is no new program."""
    import jax
    import jax.numpy as jnp

    return jax.tree_util.tree_map(lambda x: jnp.asarray(x) if isinstance(x, float) else x,
                                  model)


def orc_jit_one(net) -> dict:
    train, target, d_test = _orc_sequences(net)
    one, _ = _fit_forecast(net.washout, net.test)
    ys, fit = one(_traceable(_orc_model(net, own_draw=False)), train, target)
    return {"nrmse": _nrmse(np.asarray(ys), d_test),
            "train_nrmse": _nrmse(np.asarray(fit), target[net.washout :])}


def orc_vmap_cell(nets) -> list[dict]:
    """One vmapped call for the networks of one grid cell (same hyperparameters)."""
    import jax

    train, target, d_test = _orc_sequences(nets[0])
    _, many = _fit_forecast(nets[0].washout, nets[0].test)
    models = [_traceable(_orc_model(n, own_draw=False)) for n in nets]
    stacked = jax.tree_util.tree_map(lambda *a: jax.numpy.stack(a), *models)
    ys, fit = many(stacked, train, target)
    ys, fit = np.asarray(ys), np.asarray(fit)
    return [{"nrmse": _nrmse(ys[i], d_test), "train_nrmse": _nrmse(fit[i], target[nets[0].washout:])}
            for i in range(len(nets))]


def ridge_oracle(net) -> dict:
    """The NumPy oracle with ORC's ridge readout, for the agreement of the ORC runs."""
    import reference

    net_np = type(net)(**{**net.__dict__, "W": _scaled(net)})  # the W the ORC runs get
    out = reference.run(net_np, ridge=ORC_BETA)
    return {"nrmse": out["nrmse"], "train_nrmse": out["train_nrmse"]}


PER_NETWORK = {"numpy": numpy_one, "reservoirpy": reservoirpy_one, "orc-docs": orc_docs_one,
               "orc-jit": orc_jit_one, "numpy-ridge": ridge_oracle}
# Peers timed, in the order printed; numpy-ridge only checks the ORC runs.
TIMED = ("numpy", "reservoirpy", "orc-docs", "orc-jit", "orc-vmap")


def _chunk(fn, items):
    """Runs in a pool process: results and seconds of ``fn`` over ``items``."""
    t0 = time.perf_counter()
    out = [fn(x) for x in items]
    return out, time.perf_counter() - t0


def available(name: str) -> bool:
    try:
        if name == "reservoirpy":
            import reservoirpy  # noqa: F401
        elif name.startswith("orc"):
            _orc()
        import joblib  # noqa: F401
    except ImportError:
        return False
    return True


def run_pool(name: str, groups: list[list], n_jobs: int | None = None) -> tuple[list, float]:
    """Run peer ``name`` over ``groups`` (lists of rebuilt networks: one grid cell each for
    ``orc-vmap``, else any grouping) on ``n_jobs`` processes (default: every core).

    Returns ``(results per network in input order, wall seconds)``. The wall time starts
    after each process has run one warm-up group (its imports and, for ORC, compilation are
    a start-up cost paid once per process and size, reported apart by the caller)."""
    from joblib import Parallel, delayed

    n_jobs = n_jobs or os.cpu_count() or 1
    if name == "orc-vmap":
        def fn(group):
            return orc_vmap_cell(group)
    else:
        def fn(group, one=PER_NETWORK[name]):
            return [one(net) for net in group]
    # Contiguous, balanced shares of the groups per process.
    shares = [groups[i::n_jobs] for i in range(n_jobs)]
    with Parallel(n_jobs=n_jobs, backend="loky") as pool:
        # One warm-up group per process: imports and (ORC) compilation for this size.
        pool(delayed(_chunk)(fn, groups[:1]) for _ in range(n_jobs))
        t0 = time.perf_counter()
        outs = pool(delayed(_chunk)(fn, share) for share in shares if share)
        wall = time.perf_counter() - t0
    # Fresh processes for the next pool: ORC as documented compiles a program per network,
    # and a process that has compiled a few hundred runs out of memory maps (LLVM fails).
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)
    results = [None] * len(groups)
    for j, (out, _) in enumerate(outs):
        for k, res in enumerate(out):
            results[j + k * n_jobs] = res
    return [r for group in results for r in group], wall
