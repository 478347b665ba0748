"""The sine warm-up of the navigation paper (docs/science/navigation.md §C1-C2): u(n) = sin(n /
divisor) -> d(n) = amplitude * sin(n / divisor)^power with output feedback, and the
perturbation-recovery test after training (noise on the input, then a half-period phase jump)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import MISSING

from esnsweep.runtime.checks import boolean, integer, number
from esnsweep.runtime.studies import Study

# A network has recovered when the MSE over the second half of every recovery segment is
# at most this many times its test MSE (and at most FLOOR, whichever is larger; §C2).
RECOVERED_FACTOR, RECOVERED_FLOOR = 10.0, 1e-7


@dataclass
class SineTask:
    name: str = "sine"
    divisor: float = MISSING
    amplitude: float = MISSING
    power: int = MISSING
    recovery: bool = MISSING
    noise_std: float = MISSING
    noise_steps: int = MISSING
    clean_steps: int = MISSING
    jump_steps: int = MISSING


def check(t: dict, esn: dict, grid: dict) -> None:
    number("task.divisor", t["divisor"], low=0, low_open=True, what="a number > 0")
    number("task.amplitude", t["amplitude"], low=0, low_open=True, what="a number > 0")
    integer("task.power", t["power"], low=1)
    boolean("task.recovery", t["recovery"])
    number("task.noise_std", t["noise_std"], low=0, what="a number >= 0")
    integer("task.noise_steps", t["noise_steps"], low=1)
    integer("task.clean_steps", t["clean_steps"], low=40, what="two 20-step recovery windows")
    integer("task.jump_steps", t["jump_steps"], low=40, what="two 20-step recovery windows")


def build(task: dict, esn: dict, seed: int):
    from esnsweep.studies.sine.task import build as build_task

    return build_task(task, esn, seed)


def derived(rows):
    """``recovered``: every recovery window's MSE within the §C2 threshold."""
    windows = [c for c in rows.columns if c.startswith("mse_") and c != "mse_test"]
    if not windows:
        return rows
    threshold = np.maximum(RECOVERED_FACTOR * rows["test_mse"].to_numpy(), RECOVERED_FLOOR)
    recovered = np.ones(len(rows), dtype=bool)
    for c in windows:
        recovered &= rows[c].to_numpy() <= threshold
    rows["recovered"] = recovered
    return rows


def sections(df, out, cache, options):
    from esnsweep.studies.sine.report import sections as sine_sections

    return sine_sections(df, out, cache, options)


def expectations(df, report_dir=None):
    from esnsweep.studies.sine.report import expectations as sine_expectations

    return sine_expectations(df)


def _reproduction():
    from esnsweep.studies.sine.matrix import REPRODUCTION

    return REPRODUCTION


STUDY = Study(name="sine", schema=SineTask, build=build, check=check, derived=derived,
              sections=sections, expectations=expectations, reproduction=_reproduction,
              # Its sections' tables and verdicts; the replay reads a whole row.
              report_columns=("test_mse", "recovered", "recovery_steps_noise",
                              "recovery_steps_jump"))
