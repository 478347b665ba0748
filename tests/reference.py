"""A small NumPy echo state network: the oracle the JAX engine is tested against.

Independent of esnsweep's JAX code: given the weights and sequences of a network (as
``esnsweep.rebuild`` returns them), it runs teacher forcing, the pinv/ridge readout and the
free run with plain NumPy loops, and scores them with eq. (4).
"""

import numpy as np


def teacher_forced_states(W, W_fb, W_in, d, u, washout, sampling, noise=None, leak=1.0,
                          bias=0.0):
    """x(1..washout+sampling) (steps, N) with x(n) = (1 - a) x(n-1) + a tanh(W x(n-1) +
    W_in u(n) + W_fb d(n-1) + b) (+ noise)."""
    n_units = W.shape[0]
    x = np.zeros(n_units)
    xs = []
    for n in range(1, washout + sampling + 1):
        x = (1 - leak) * x + leak * np.tanh(W @ x + W_in @ u[n] + W_fb @ d[n - 1] + bias)
        if noise is not None:
            x = x + noise[n]
        xs.append(x)
    return np.array(xs)


def readout(M, T, ridge=0.0):
    if ridge > 0:
        return np.linalg.solve(M.T @ M + ridge * np.eye(M.shape[1]), M.T @ T).T
    # pinv(M) T with MATLAB's cutoff, computed as a least-squares solve (LAPACK gelsd, the same
    # singular-value cutoff): forming pinv(M) explicitly and multiplying loses up to
    # eps * cond(M) of the fit, which for these state matrices (cond ~ 1e13) is visible.
    rtol = max(M.shape) * np.finfo(np.float64).eps
    return np.linalg.lstsq(M, T, rcond=rtol)[0].T


def free_run(W, W_fb, W_in, W_out, x, u, start, test, leak=1.0, bias=0.0):
    y = W_out @ x
    ys = []
    for n in range(start + 1, start + test + 1):
        x = (1 - leak) * x + leak * np.tanh(W @ x + W_in @ u[n] + W_fb @ y + bias)
        y = W_out @ x
        ys.append(y)
    return np.array(ys)


def nrmse_sum(y, d):
    return float(np.sqrt(np.sum(np.mean((d - y) ** 2, axis=0) / np.var(d, axis=0))))


def run(net, ridge=0.0):
    """Train and score a rebuilt network; returns a dict of states, W_out, outputs, metrics."""
    w, s, t = net.washout, net.sampling, net.test
    states = teacher_forced_states(net.W, net.W_fb, net.W_in, net.teacher, net.inputs, w, s,
                                   net.noise, net.leak_rate, net.W_bias)
    M = states[w:]
    T = net.teacher[w + 1 : w + s + 1]
    W_out = readout(M, T, ridge)
    ys = free_run(net.W, net.W_fb, net.W_in, W_out, states[-1], net.inputs, w + s, t,
                  net.leak_rate, net.W_bias)
    d_test = net.teacher[w + s + 1 : w + s + t + 1]
    return {
        "states": states,
        "W_out": W_out,
        "outputs": ys,
        "train_nrmse": nrmse_sum(M @ W_out.T, T),
        "nrmse": nrmse_sum(ys, d_test),
    }
