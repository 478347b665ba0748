"""The result-row schema: one row per network, everything needed to rebuild it and its scores.

Columns, in order: ``network_id``, ``sweep_name``, ``task``, the swept axes
(:data:`esnsweep.core.grid.AXES`, ``ridge`` among them), ``replicate``, ``design_point``
(the grid cell, design sample or search trial), ``rng_stream``; the random stream's
``seed`` and ``pairing``; ``task_config`` (the whole task config as JSON, so that a row
rebuilds its network alone), the phases ``washout``, ``sampling``, ``test``, the readout
``readout``, ``recurrent``, ``dtype``, the estimator's ``spectral_squarings`` and
``max_redraws``, the compiled ``padded_units`` and ``reservoir_matrix`` (``dense``, or
``sparse`` with ``sparse_row_width`` non-zeros per row; 0 when dense); diagnostics
``raw_spectral_radius``, ``reservoir_redraws``, ``readout_rank``, ``max_abs_w_out``, ``saturation_fraction``,
``amplitude_ratio`` (per output); metrics ``train_nrmse``, ``nrmse`` (eq. 4), ``nrmse_mean``,
``nrmse_pooled``, ``nrmse_aligned``, ``nmse_per_output``, ``test_mse``, ``train_mse``,
``mse_<window>`` and ``recovery_steps_<name>`` of the task's scored windows and recovery tests;
``diverged``, ``fb_stable`` and ``status`` (``ok``, ``diverged`` = non-finite or > 1e30,
``degenerate`` = nilpotent after every redraw). A study adds its own (``scheme``, its label,
after ``task``; its constant and derived columns) in :mod:`esnsweep.runtime.sweep`.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from esnsweep.core import esn, grid, metrics, reservoir
from esnsweep.core.taskdata import TEST, TRAIN, WASHOUT, SequenceData, TaskData


# The numeric per-network metrics of every row (a search's objective is one of these or a
# task's mse_<window> / recovery_steps_<name>).
SCALAR_METRICS = ("nrmse", "nrmse_mean", "nrmse_pooled", "nrmse_aligned", "train_nrmse",
                  "test_mse", "train_mse", "max_abs_w_out", "saturation_fraction",
                  "readout_rank")


# The per-network metrics of an input-driven task's rows (SequenceData): regression and
# forecasting, the free run, classification.
SEQUENCE_METRICS = ("nrmse", "mse", "r2", "train_nrmse", "free_run_nrmse", "valid_steps",
                    "valid_lyapunov_times", "memory_capacity", "accuracy", "train_accuracy",
                    "max_abs_w_out", "saturation_fraction", "readout_rank")


def _network_columns(batch: pd.DataFrame, cfg, n_pad: int, phases: dict,
                     row_width: int = 0) -> pd.DataFrame:
    """What identifies a network and rebuilds it: its id, axes, stream, the whole task
    config (so that rebuild() needs nothing but the row), phases, readout, padded size."""
    t, e = cfg.task, cfg.esn
    df = batch[["network_id", *grid.AXES, "replicate", "design_point",
                "rng_stream"]].reset_index(drop=True)
    df.insert(1, "sweep_name", cfg.sweep_name)
    df.insert(2, "task", t["name"])
    df["seed"] = np.int64(cfg.seed)
    df["pairing"] = cfg.grid["pairing"]
    df["task_config"] = json.dumps(t, sort_keys=True)
    for key in ("washout", "sampling", "test"):
        df[key] = np.int64(phases[key])
    for key in ("spectral_squarings", "max_redraws"):
        df[key] = np.int64(e[key])
    df["readout"] = e["readout"]
    df["recurrent"] = bool(e.get("recurrent", True))
    df["dtype"] = e["dtype"]
    df["padded_units"] = np.int64(n_pad)
    df["reservoir_matrix"] = "sparse" if row_width else "dense"
    df["sparse_row_width"] = np.int64(row_width)
    return df


def sequence_rows(batch: pd.DataFrame, r, cfg, data: SequenceData,
                  n_pad: int, row_width: int = 0) -> pd.DataFrame:
    """The rows of an input-driven task (:mod:`esnsweep.core.sequences`): ``washout``,
    ``sampling`` and ``test`` are the task's washout, training and test steps (sequences,
    to classify); the metrics of its objective, NaN for the others; ``nmse_per_output`` and,
    for the memory task, ``memory_curve`` (r^2 per delay) as list columns;
    ``class_recall`` to classify."""
    classify = data.objective == "classify"
    roles = data.sequence_roles() if classify else None
    counts = ((int((roles == TRAIN).sum()), int((roles == TEST).sum())) if classify
              else (len(data.rows(TRAIN)), len(data.rows(TEST))))
    washout = int(((data.role[0] == WASHOUT).cumprod()[1:]).sum())
    df = _network_columns(batch, cfg, n_pad, {"washout": washout, "sampling": counts[0],
                                              "test": counts[1]}, row_width)
    df["objective"] = data.objective
    df["raw_spectral_radius"] = r.raw_radius
    df["reservoir_redraws"] = r.redraws.astype(np.int64)
    df["readout_rank"] = r.readout_rank.astype(np.int64)
    df["max_abs_w_out"] = r.max_abs_w_out
    df["saturation_fraction"] = r.saturation_fraction
    memory = (data.extra or {}).get("memory", False) if isinstance(data.extra, dict) else False
    if classify:
        df["accuracy"] = r.accuracy
        df["train_accuracy"] = r.train_accuracy
        df["class_recall"] = list(r.recall)
        bad = ~np.isfinite(r.accuracy)
    else:
        df["train_nrmse"] = r.train_nrmse
        df["nrmse"] = r.nrmse
        df["mse"] = r.mse
        df["r2"] = r.r2
        df["nmse_per_output"] = list(r.nmse_per_output)
        if cfg.esn.get("ridge_select", "none") == "validation":
            df["validation_fraction"] = float(cfg.esn["validation_fraction"])
            df["validation_nrmse"] = r.validation_nrmse
        if memory:
            df["memory_capacity"] = np.where(np.isfinite(r.r2_per_output).all(axis=1),
                                             r.r2_per_output.sum(axis=1), np.nan)
            df["memory_curve"] = list(r.r2_per_output)
        if data.free_run:
            df["free_run_nrmse"] = r.free_run_nrmse
            df["valid_steps"] = r.valid_steps.astype(np.int64)
            steps = data.lyapunov_time
            df["valid_lyapunov_times"] = (r.valid_steps / steps if steps > 0
                                          else np.full(len(df), np.nan))
        bad = metrics.is_diverged(r.nrmse) | np.any(metrics.is_diverged(r.nmse_per_output),
                                                    axis=1)
    degenerate = r.raw_radius < reservoir.DEGENERATE_RADIUS
    df["diverged"] = bad & ~degenerate
    df["status"] = np.where(degenerate, "degenerate", np.where(bad, "diverged", "ok"))
    return df


def result_rows(batch: pd.DataFrame, r: esn.Result, cfg, data: TaskData,
                n_pad: int, row_width: int = 0) -> pd.DataFrame:
    """The rows of ``batch`` (network table rows) computed with result ``r`` by the
    bucket's program (``n_pad`` units, ``row_width`` 0 = dense)."""
    if isinstance(data, SequenceData):
        return sequence_rows(batch, r, cfg, data, n_pad, row_width)
    e = cfg.esn
    df = _network_columns(batch, cfg, n_pad, e, row_width)
    df["raw_spectral_radius"] = r.raw_radius
    df["reservoir_redraws"] = r.redraws.astype(np.int64)
    df["readout_rank"] = r.readout_rank.astype(np.int64)
    df["max_abs_w_out"] = r.max_abs_w_out
    df["train_nrmse"] = r.train_nrmse
    df["nrmse"] = r.nrmse
    df["nrmse_mean"] = r.nrmse_mean
    df["nrmse_pooled"] = r.nrmse_pooled
    df["nrmse_aligned"] = r.nrmse_aligned
    df["nmse_per_output"] = list(r.nmse_per_output)
    df["amplitude_ratio"] = list(r.amplitude_ratio)
    df["saturation_fraction"] = r.saturation_fraction
    df["test_mse"] = r.test_mse
    df["train_mse"] = r.train_mse
    for k, (name, _, _) in enumerate(data.windows):
        df[f"mse_{name}"] = r.window_mse[:, k]
    for k, (name, *_) in enumerate(data.recoveries):
        df[f"recovery_steps_{name}"] = r.recovery_steps[:, k].astype(np.int64)
    degenerate = r.raw_radius < reservoir.DEGENERATE_RADIUS
    diverged = metrics.is_diverged(r.nrmse) | np.any(
        metrics.is_diverged(r.nmse_per_output), axis=1
    )
    ratio_ok = np.all((r.amplitude_ratio >= 0.5) & (r.amplitude_ratio <= 2.0), axis=1)
    df["diverged"] = diverged
    df["fb_stable"] = ~diverged & ~degenerate & (r.saturation_fraction < 0.5) & ratio_ok
    df["status"] = np.where(degenerate, "degenerate", np.where(diverged, "diverged", "ok"))
    return df
