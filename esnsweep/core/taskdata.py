"""What a study gives the engine: the teacher and input sequences and how to score them.

Host-side NumPy, shared by every network of a sweep. A study builds it from its task config
(``Study.build`` in :mod:`esnsweep.runtime.studies`); the engine knows nothing else of a study.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class TaskData:
    """Sequences over n = 0..steps (index n is time step n).

    ``teacher`` (steps + 1, L), ``inputs`` (steps + 1, K). ``period``: samples per loop for
    the phase-aligned error (0 = none). ``test_steps``: steps of the free run. ``windows``:
    named (start, stop) step ranges of the free run scored separately (absolute n, stop
    exclusive; the row gets ``mse_<name>``), ``recoveries``: (name, perturbation_start,
    evaluation_start, evaluation_stop) of recovery tests (``recovery_steps_<name>``).
    ``reset_before_test``: the free run starts from x = 0 (a separate test sequence).
    ``phases``: (washout, sampling, test) when the task fixes them itself, else None (the
    ``esn.*`` phases). ``extra``: the study's own payload (the motor study's arm coding),
    which the engine never looks at.
    """

    name: str
    teacher: np.ndarray
    inputs: np.ndarray
    period: int
    test_steps: int
    windows: tuple = ()
    recoveries: tuple = ()
    reset_before_test: bool = False
    output_activation: str = "identity"
    phases: tuple | None = None
    extra: Any = None

    @property
    def n_outputs(self) -> int:
        return self.teacher.shape[1]

    @property
    def n_inputs(self) -> int:
        return self.inputs.shape[1]
