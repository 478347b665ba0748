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


def sequence_run(net):
    """An input-driven network of the data task, from its rebuilt weights and sequences, in
    plain NumPy loops, one sequence at a time: teacher-forced states, the centred readout
    (an unpenalised intercept) by least squares or ridge, the test predictions (closed loop
    on the test steps with output feedback), the free run and the metrics. Returns a dict."""
    d = net.data
    role = d.role  # (S, T+1): 0 washout, 1 train, 2 test
    S, T = d.n_sequences, d.steps
    N = net.W.shape[0]
    a = net.leak_rate

    def run(W_out=None, b=None):
        xs = np.zeros((S, T + 1, N))
        for s in range(S):
            x = np.zeros(N)
            for n in range(1, T + 1):
                fb = d.targets[s, n - 1] if d.targets.shape[2] else np.zeros(0)
                if W_out is not None and role[s, n] == 2:
                    fb = W_out @ x + b
                pre = net.W @ x + net.W_in @ d.inputs[s, n] + net.W_bias
                if net.feedback:
                    pre = pre + net.W_fb @ fb
                x = (1 - a) * x + a * np.tanh(pre)
                if net.noise is not None and role[s, n] != 2:
                    x = x + net.noise[s, n]
                xs[s, n] = x
        return xs

    def fit(M, Y, ridge):
        mu_m, mu_y = M.mean(axis=0), Y.mean(axis=0)
        Mc, Yc = M - mu_m, Y - mu_y
        if ridge > 0:
            W = np.linalg.solve(Mc.T @ Mc + ridge * np.eye(N), Mc.T @ Yc).T
        else:
            W = np.linalg.lstsq(Mc, Yc, rcond=max(Mc.shape) * np.finfo(float).eps)[0].T
        return W, mu_y - W @ mu_m

    ridge = float(net.row["ridge"]) if net.row["readout"] == "ridge" else 0.0
    xs = run()
    out = {"states": xs}
    if d.objective == "classify":
        seq_test = np.array([(r == 2).any() for r in role])
        if d.state == "last":
            last = [np.flatnonzero(r != 0)[-1] for r in role]
            F = np.array([xs[s, last[s]] for s in range(S)])
        else:
            F = np.array([xs[s][role[s] != 0].mean(axis=0) for s in range(S)])
        Y = np.eye(d.n_classes)[d.labels]
        W, b = fit(F[~seq_test], Y[~seq_test], ridge)
        pred = np.argmax(F[seq_test] @ W.T + b, axis=1)
        out.update(W_out=W, b_out=b, accuracy=float(np.mean(pred == d.labels[seq_test])))
        return out
    train = [(s, n) for n in range(1, T + 1) for s in range(S) if role[s, n] == 1]
    test = [(s, n) for n in range(1, T + 1) for s in range(S) if role[s, n] == 2]
    M = np.array([xs[s, n] for s, n in train])
    Y = np.array([d.targets[s, n] for s, n in train])
    W, b = fit(M, Y, ridge)
    if net.feedback:
        xs = run(W, b)
    P = np.array([W @ xs[s, n] + b for s, n in test])
    D = np.array([d.targets[s, n] for s, n in test])
    nmse = np.mean((P - D) ** 2, axis=0) / np.var(D, axis=0)
    out.update(W_out=W, b_out=b, test=P, test_targets=D, nrmse=float(np.sqrt(nmse.mean())),
               r2=float(1 - nmse.mean()))
    if d.free_run:
        s, n0 = train[-1]
        x = xs[s, n0].copy()
        ys = []
        for _ in range(d.free_run):
            y = W @ x + b
            pre = net.W @ x + net.W_in @ y + net.W_bias + (net.W_fb @ y if net.feedback else 0)
            x = (1 - a) * x + a * np.tanh(pre)
            ys.append(W @ x + b)
        ys = np.array(ys)
        truth = D[: d.free_run]
        err = np.linalg.norm(ys - truth, axis=1) / np.sqrt(np.mean(np.sum(truth**2, axis=1)))
        over = np.flatnonzero(~(err <= d.valid_threshold))
        out.update(free_run=ys, valid_steps=int(over[0]) if len(over) else d.free_run)
    return out
