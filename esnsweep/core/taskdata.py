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


# Roles of a step of an input-driven sequence (SequenceData.role).
WASHOUT, TRAIN, TEST = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class SequenceData:
    """An input-driven task over ``S`` sequences (the data task), host-side NumPy.

    Every sequence starts from x = 0 and runs over its steps n = 1..len_s; the arrays are
    padded to the longest, ``T`` steps. ``inputs`` (S, T + 1, K): u_s(n) at row n (row 0
    unused); ``targets`` (S, T + 1, L): d_s(n), the readout's target at step n, and with
    output feedback the teacher d_s(n - 1) of step n (row 0 = 0). ``role`` (S, T + 1): each
    step's :data:`WASHOUT` (its state is not read; padding too), :data:`TRAIN` (a row of the
    readout's regression) or :data:`TEST` (a scored prediction). One series split in time is
    one sequence whose roles run washout, train, test (the test continues from the training
    state); several sequences are split whole, each with its washout.

    ``objective``: ``regress`` (d(n) from the states at the train / test steps) or
    ``classify`` (one label per sequence, ``labels`` (S,) in 0..n_classes-1, read from the
    last or the mean state after the washout, ``state``); a sequence's role is then that of
    its steps after the washout. ``free_run``: steps of a closed-loop generation from the end
    of the training part of a single series, the output fed back as the next input (its
    truth: the first ``free_run`` test targets). ``target_scale`` (L,): the data units of one
    normalised target unit (the rows' ``mse`` is in data units). ``lyapunov_time``: steps per
    Lyapunov time of the generating system (0 = unknown), for ``valid_lyapunov_times``.
    ``extra``: the study's payload (column names, the data's hash), never read by the engine.
    """

    name: str
    inputs: np.ndarray
    targets: np.ndarray
    role: np.ndarray
    objective: str = "regress"
    labels: np.ndarray | None = None
    n_classes: int = 0
    state: str = "last"
    free_run: int = 0
    valid_threshold: float = 0.4
    target_scale: np.ndarray | None = None
    lyapunov_time: float = 0.0
    readout_bias: bool = True
    extra: Any = None

    @property
    def n_outputs(self) -> int:
        return self.targets.shape[2]

    @property
    def n_inputs(self) -> int:
        return self.inputs.shape[2]

    @property
    def n_sequences(self) -> int:
        return self.inputs.shape[0]

    @property
    def steps(self) -> int:
        return self.inputs.shape[1] - 1

    def rows(self, role: int) -> np.ndarray:
        """Flat indices ``(n - 1) * S + s`` of the steps of ``role``, in the layout the
        engine's loop writes its states (step-major, then sequence)."""
        r = self.role[:, 1:].T  # (T, S)
        return np.flatnonzero(r.reshape(-1) == role).astype(np.int32)

    def sequence_roles(self) -> np.ndarray:
        """Per sequence (classify): TRAIN or TEST, the role of its steps after the washout."""
        return np.array([TEST if (r == TEST).any() else TRAIN for r in self.role], np.int8)

    def last_rows(self) -> np.ndarray:
        """Per sequence, the flat row of its last step (its last state)."""
        s = self.n_sequences
        last = np.array([np.flatnonzero(r != WASHOUT)[-1] if (r != WASHOUT).any() else 1
                         for r in self.role])
        return ((last - 1) * s + np.arange(s)).astype(np.int32)
