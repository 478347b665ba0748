"""Compose the Hydra configuration and check every value before any compute.

``compose(overrides)`` runs Hydra's compose API on ``configs/config.yaml`` (the ``sweep``
group is ``sweeps/``). ``validate(cfg)`` returns a :class:`SweepConfig` or raises
:class:`ConfigError` whose message is one line naming the key, the bad value and what is
allowed. The command line turns a ConfigError into that line and exit status 2.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

from esnsweep import arm

PACKAGE_ROOT = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_ROOT.parent
CONFIG_DIR = REPO_ROOT / "configs"
SWEEP_DIR = REPO_ROOT / "sweeps"

DTYPES = ("float64", "float32")
READOUTS = ("pinv", "ridge")
PAIRINGS = ("independent", "common")
TASKS = ("motor_primitives", "sine", "navigation")


def cache_dir() -> Path:
    """Where esnsweep keeps compiled programs and generated demonstration logs:
    ``$ESNSWEEP_CACHE_DIR`` or ``~/.cache/esnsweep``."""
    return Path(os.environ.get("ESNSWEEP_CACHE_DIR", os.path.expanduser("~/.cache/esnsweep")))


class ConfigError(ValueError):
    """A user mistake in the configuration; the message is one line."""


def available_sweeps() -> list[str]:
    return sorted(
        str(p.relative_to(SWEEP_DIR).with_suffix("")) for p in SWEEP_DIR.rglob("*.yaml")
    )


def compose(overrides: list[str]):
    """Compose ``configs/config.yaml`` with command-line overrides; returns a DictConfig."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    for o in overrides:
        if o.startswith("sweep="):
            name = o.split("=", 1)[1]
            if name not in available_sweeps():
                raise ConfigError(
                    f"sweep={name!r} is not a sweep; available: {', '.join(available_sweeps())}"
                )
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
            return hydra_compose("config", overrides=list(overrides))
    except Exception as e:  # Hydra's messages are multi-line; keep the informative line.
        lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        msg = " ".join(lines[:2]) if lines else type(e).__name__
        raise ConfigError(f"bad override: {msg}") from None
    finally:
        GlobalHydra.instance().clear()


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """The validated configuration. ``raw`` is the resolved config as plain containers."""

    raw: dict
    sweep_name: str
    seed: int
    task: dict
    grid: dict
    esn: dict
    output_dir: Path
    report_dir: Path
    overwrite: bool
    dry_run: bool
    shard_index: int
    shard_count: int
    memory_budget_mb: float
    workers: int | str
    batch_size: int | None
    chunk_size: int
    progress: bool
    report: bool

    def identity(self) -> str:
        """Hash of everything that determines the results (not where or how they run)."""
        keep = {k: self.raw[k] for k in ("sweep_name", "seed", "task", "grid", "esn")}
        blob = json.dumps(keep, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number_list(key, values, *, low=None, high=None, low_open=False, integer=False, what="",
                 unique=True):
    if not isinstance(values, (list, tuple)):
        raise ConfigError(f"{key}={values!r} must be a list, e.g. {key}='[1,2]'")
    if len(values) == 0:
        raise ConfigError(f"{key}=[] is empty; give at least one value")
    for v in values:
        if integer and not _is_int(v):
            raise ConfigError(f"{key} value {v!r} is not an integer; allowed: {what}")
        if not _is_number(v):
            raise ConfigError(f"{key} value {v!r} is not a finite number; allowed: {what}")
        if low is not None and (v < low or (low_open and v == low)):
            raise ConfigError(f"{key} value {v!r} is out of range; allowed: {what}")
        if high is not None and v > high:
            raise ConfigError(f"{key} value {v!r} is out of range; allowed: {what}")
    dupes = sorted({v for v in values if list(values).count(v) > 1})
    if unique and dupes:
        raise ConfigError(f"{key} has duplicate values {dupes}; each value may appear once")
    return [int(v) if integer else float(v) for v in values]


def _int(key, v, *, low, what=None):
    if not _is_int(v) or v < low:
        raise ConfigError(f"{key}={v!r} must be an integer >= {low}" + (f" ({what})" if what else ""))
    return int(v)


def _number(key, v, *, low=None, low_open=False, what=""):
    if not _is_number(v) or (low is not None and (v < low or (low_open and v == low))):
        raise ConfigError(f"{key}={v!r} is not allowed; allowed: {what}")
    return float(v)


def _bool(key, v):
    if not isinstance(v, bool):
        raise ConfigError(f"{key}={v!r} must be true or false")
    return v


def _choice(key, v, allowed):
    if v not in allowed:
        raise ConfigError(f"{key}={v!r} is not one of {', '.join(allowed)}")
    return v


def _writable_dir(key, path: Path) -> Path:
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{key}={str(path)!r} is a file; give a folder")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}={str(path)!r} is not writable (checked {str(probe)!r})")
    return path


def validate(cfg) -> SweepConfig:
    """Check every key of a composed config (DictConfig or dict)."""
    from omegaconf import DictConfig, OmegaConf

    if isinstance(cfg, DictConfig):
        try:
            raw = OmegaConf.to_container(cfg, resolve=True)
        except Exception as e:
            raise ConfigError(f"config does not resolve: {str(e).splitlines()[0]}") from None
    else:
        raw = dict(cfg)
    raw = _plain(raw)

    name = raw.get("sweep_name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"sweep_name={name!r} must be a non-empty string")
    seed = raw.get("seed")
    if not _is_int(seed) or not 0 <= seed < 2**31:
        raise ConfigError(f"seed={seed!r} must be an integer in [0, 2^31)")

    t = _validate_task(dict(raw["task"]))
    p = t.get("samples_per_loop", 0)

    g = dict(raw["grid"])
    g["spectral_radius"] = _number_list(
        "grid.spectral_radius", g["spectral_radius"], low=0, low_open=True, what="numbers > 0"
    )
    g["connectivity"] = _number_list(
        "grid.connectivity", g["connectivity"], low=0, low_open=True, high=1, what="numbers in (0, 1]"
    )
    g["feedback_range"] = _number_list(
        "grid.feedback_range", g["feedback_range"], low=0, what="numbers >= 0"
    )
    g["n_units"] = _number_list(
        "grid.n_units", g["n_units"], low=1, integer=True, what="integers >= 1"
    )
    if max(g["n_units"]) > 4096:
        raise ConfigError(f"grid.n_units value {max(g['n_units'])} is too large; allowed: 1..4096")
    g["input_scaling"] = _number_list(
        "grid.input_scaling", g["input_scaling"], low=0, what="numbers >= 0"
    )
    g["noise_level"] = _number_list("grid.noise_level", g["noise_level"], low=0,
                                    what="numbers >= 0")
    g["replicates"] = _int("grid.replicates", g["replicates"], low=1)
    _choice("grid.pairing", g["pairing"], PAIRINGS)

    e = dict(raw["esn"])
    _int("esn.washout", e["washout"], low=0)
    sampling = _int("esn.sampling", e["sampling"], low=1)
    test = _int("esn.test", e["test"], low=1)
    if t["name"] != "navigation" and sampling < max(g["n_units"]):
        raise ConfigError(
            f"esn.sampling={sampling} is shorter than the largest reservoir "
            f"(grid.n_units up to {max(g['n_units'])}); the readout needs sampling >= n_units"
        )
    if p and test < p:
        raise ConfigError(
            f"esn.test={test} is shorter than one loop (task.samples_per_loop={p}); "
            f"allowed: test >= samples_per_loop"
        )
    _choice("esn.readout", e["readout"], READOUTS)
    _bool("esn.recurrent", e["recurrent"])
    ridge = _number("esn.ridge", e["ridge"], low=0, what="a number >= 0")
    if e["readout"] == "ridge" and ridge <= 0:
        raise ConfigError("esn.ridge=0.0 with esn.readout=ridge; allowed: ridge > 0 (or readout=pinv)")
    if e["readout"] == "pinv" and ridge != 0:
        raise ConfigError(f"esn.ridge={ridge} is set but esn.readout=pinv; use esn.readout=ridge")
    _choice("esn.dtype", e["dtype"], DTYPES)
    _int("esn.spectral_squarings", e["spectral_squarings"], low=8, what="accuracy ~ 2^-m")
    _int("esn.max_redraws", e["max_redraws"], low=0)

    shard = raw.get("shard")
    try:
        si, sn = (int(x) for x in str(shard).split("/"))
    except ValueError:
        si, sn = -1, 0
    if not 0 <= si < sn:
        raise ConfigError(f"shard={shard!r} must be 'i/n' with 0 <= i < n, e.g. shard=0/4")

    out = raw.get("output_dir")
    if out is not None and not isinstance(out, str):
        raise ConfigError(f"output_dir={out!r} must be a path or null")
    output_dir = Path(out) if out else Path("results") / name
    _writable_dir("output_dir", output_dir)
    rep = raw.get("report_dir")
    if rep is not None and not isinstance(rep, str):
        raise ConfigError(f"report_dir={rep!r} must be a path or null")
    report_dir = Path(rep) if rep else Path("reports") / name

    budget = _number("memory_budget_mb", raw.get("memory_budget_mb"), low=0, low_open=True,
                     what="a number of MiB > 0")
    batch = raw.get("batch_size")
    if batch is not None:
        batch = _int("batch_size", batch, low=1)
    chunk = _int("chunk_size", raw.get("chunk_size"), low=1)
    workers = raw.get("workers")
    if workers != "auto":
        workers = _int("workers", workers, low=1, what="or auto")

    raw["grid"] = g
    return SweepConfig(
        raw=raw,
        sweep_name=name,
        seed=int(seed),
        task=t,
        grid=g,
        esn=e,
        output_dir=output_dir,
        report_dir=report_dir,
        overwrite=_bool("overwrite", raw.get("overwrite")),
        dry_run=_bool("dry_run", raw.get("dry_run")),
        shard_index=si,
        shard_count=sn,
        memory_budget_mb=budget,
        workers=workers,
        batch_size=batch,
        chunk_size=chunk,
        progress=_bool("progress", raw.get("progress")),
        report=_bool("report", raw.get("report")),
    )


def _validate_task(t: dict) -> dict:
    name = t.get("name")
    _choice("task.name", name, TASKS)
    if name == "motor_primitives":
        _choice("task.scheme", t["scheme"], arm.SCHEMES)
        _choice("task.normalisation", t["normalisation"], ("default",) + arm.NORMALISATIONS)
        _int("task.samples_per_loop", t["samples_per_loop"], low=4)
        center = _number_list("task.center", t["center"], what="two finite numbers (px)",
                              unique=False)
        if len(center) != 2:
            raise ConfigError(f"task.center={t['center']!r} must have exactly 2 values (x, y)")
        _number("task.half_width", t["half_width"], low=0, low_open=True, what="a number > 0 (px)")
        _number("task.half_height", t["half_height"], low=0, low_open=True,
                what="a number > 0 (px)")
        lengths = t["segment_lengths"]
        if not isinstance(lengths, list) or len(lengths) != 3:
            raise ConfigError(
                f"task.segment_lengths={lengths!r} must be a list of 3 segment lengths (px)"
            )
        for v in lengths:
            if not _is_number(v) or v <= 0:
                raise ConfigError(f"task.segment_lengths value {v!r} must be a number > 0 (px)")
        _number("task.end_orientation", t["end_orientation"], what="an angle in radians")
        if t["elbow"] not in (-1, 1) or isinstance(t["elbow"], bool):
            raise ConfigError(f"task.elbow={t['elbow']!r} must be -1 or 1")
    elif name == "navigation":
        _choice("task.inputs", t["inputs"], ("img", "x"))
        if t["train_log"] not in (1, 2) or isinstance(t["train_log"], bool):
            raise ConfigError(f"task.train_log={t['train_log']!r} must be 1 or 2 (tested on the other)")
        _int("task.presentations", t["presentations"], low=1)
        _choice("task.evaluation", t["evaluation"], ("offline", "online"))
        for k in ("controllers", "tries", "repeats"):
            _int(f"task.{k}", t[k], low=1)
    else:
        _number("task.divisor", t["divisor"], low=0, low_open=True, what="a number > 0")
        _number("task.amplitude", t["amplitude"], low=0, low_open=True, what="a number > 0")
        _int("task.power", t["power"], low=1)
        _bool("task.recovery", t["recovery"])
        _number("task.noise_std", t["noise_std"], low=0, what="a number >= 0")
        _int("task.noise_steps", t["noise_steps"], low=1)
        _int("task.clean_steps", t["clean_steps"], low=40, what="two 20-step recovery windows")
        _int("task.jump_steps", t["jump_steps"], low=40, what="two 20-step recovery windows")
    return t


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj
