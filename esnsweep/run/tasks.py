"""The tasks a sweep can train on: teacher and input sequences plus how to score them.

Host-side NumPy; the result is shared by every network of a sweep.

- ``motor_primitives`` (SCIENCE.md §A): no input; the teacher is the arm's figure eight in
  one of four codings (``esnsweep.studies.motor.arm``).
- ``sine`` (SCIENCE.md §C1-C2): input u(n) = sin(n / divisor), teacher
  d(n) = amplitude * sin(n / divisor)^power, with output feedback. With ``recovery: true``
  the free run continues after the test window with ``noise_steps`` of white noise
  N(0, noise_std^2) added to the input, ``clean_steps`` clean steps, then a half-period
  phase jump (u(n) = sin((n + pi * divisor) / divisor) = -sin(n / divisor)) for
  ``jump_steps``, and the teacher jumps with it.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from esnsweep.studies.motor import arm

TASKS = ("motor_primitives", "sine", "navigation")
# Running-MSE window (steps) of the recovery time.
RECOVERY_WINDOW = 20


@dataclasses.dataclass(frozen=True)
class TaskData:
    """Sequences over n = 0..steps (index n is time step n).

    ``teacher`` (steps + 1, L), ``inputs`` (steps + 1, K). ``period``: samples per loop for
    the phase-aligned error (0 = none). ``windows``: named (start, stop) step ranges of the
    free run scored separately (absolute n, stop exclusive), ``recoveries``: (name,
    perturbation_start, evaluation_start, evaluation_stop) of the recovery test.
    ``arm_teacher``: the motor task's coding (for replay on the arm), else None.
    """

    name: str
    teacher: np.ndarray
    inputs: np.ndarray
    period: int
    test_steps: int
    windows: tuple = ()
    recoveries: tuple = ()
    arm_teacher: arm.Teacher | None = None
    reset_before_test: bool = False
    output_activation: str = "identity"
    # (washout, sampling, test) fixed by the task itself (navigation: the logs), else None.
    phases: tuple | None = None

    @property
    def n_outputs(self) -> int:
        return self.teacher.shape[1]

    @property
    def n_inputs(self) -> int:
        return self.inputs.shape[1]


def motor_teacher(task: dict) -> arm.Teacher:
    return arm.make_teacher(
        task["scheme"],
        task["normalisation"],
        task["samples_per_loop"],
        arm.FigureEight(tuple(task["center"]), task["half_width"], task["half_height"]),
        arm.ArmGeometry(tuple(task["segment_lengths"]), task["end_orientation"], task["elbow"]),
    )


def free_run_steps(task: dict, esn: dict) -> int:
    """Steps of the free run: the test window, plus the recovery segments if any."""
    extra = 0
    if task["name"] == "sine" and task.get("recovery"):
        extra = task["noise_steps"] + task["clean_steps"] + task["jump_steps"]
    return esn["test"] + extra


@functools.lru_cache(maxsize=1)
def navigation_logs() -> dict:
    """The two demonstration logs (generated once, cached on disk with their checksums, and
    kept in memory: rebuilding or training many networks reads them once)."""
    from esnsweep.studies.navigation import demonstrations
    from esnsweep.run.config import cache_dir

    folder = cache_dir() / "demonstrations"
    logs = {}
    for seed, steps in demonstrations.LOG_STEPS.items():
        path = folder / f"log{seed}.npz"
        try:
            logs[seed] = demonstrations.load(path)
        except (OSError, ValueError):
            folder.mkdir(parents=True, exist_ok=True)
            logs[seed] = demonstrations.demonstration(seed, steps)
            demonstrations.save(logs[seed], path)
    return logs


def navigation(task: dict) -> TaskData:
    """Train on log ``train_log`` presented ``presentations`` times, test on the other log
    from x(0) = 0 (SCIENCE.md §C6.1). Inputs: the 144 HSV values (img) or the target x
    coordinate (x); outputs: the two wheel commands, tanh output units."""
    logs = navigation_logs()
    train, test = logs[task["train_log"]], logs[3 - task["train_log"]]
    key = "hsv" if task["inputs"] == "img" else "x"

    def inputs(log):
        v = np.asarray(log[key], np.float64)
        return v.reshape(len(v), -1)

    reps = task["presentations"]
    u = np.concatenate([np.zeros((1, inputs(train).shape[1])),
                        np.tile(inputs(train), (reps, 1)), inputs(test)])
    d = np.concatenate([np.zeros((1, 2)), np.tile(train["command"], (reps, 1)),
                        test["command"]]).astype(np.float64)
    n_train, n_test = reps * len(train["command"]), len(test["command"])
    return TaskData("navigation", d, u, 0, n_test, reset_before_test=True,
                    output_activation="tanh", phases=(0, n_train, n_test))


def build(task: dict, esn: dict, seed: int) -> TaskData:
    """The task's sequences for phases ``esn`` (washout, sampling, test)."""
    if task["name"] == "navigation":
        return navigation(task)
    teach_end = esn["washout"] + esn["sampling"]
    steps = teach_end + free_run_steps(task, esn)
    n = np.arange(steps + 1, dtype=np.float64)
    if task["name"] == "motor_primitives":
        t = motor_teacher(task)
        return TaskData("motor_primitives", t.sequence(steps + 1), np.zeros((steps + 1, 0)),
                        task["samples_per_loop"], esn["test"], arm_teacher=t)
    if task["name"] != "sine":
        raise ValueError(f"task.name={task['name']!r} is not one of {', '.join(TASKS)}")
    div, amp, power = task["divisor"], task["amplitude"], task["power"]
    phase = np.zeros_like(n)
    u = np.sin(n / div)
    windows = [("test", teach_end + 1, teach_end + esn["test"] + 1)]
    recoveries = []
    if task.get("recovery"):
        a = teach_end + esn["test"] + 1  # first perturbed step
        b = a + task["noise_steps"]  # first clean step
        c = b + task["clean_steps"]  # first jumped step
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5EED]))
        u[a:b] = u[a:b] + rng.normal(0.0, task["noise_std"], b - a)
        phase[c:] = np.pi * div
        u[c:] = np.sin((n[c:] + phase[c:]) / div)
        half = task["clean_steps"] // 2
        windows += [("noise_recovery", b + half, c), ("jump_recovery", c + task["jump_steps"] // 2,
                                                     c + task["jump_steps"])]
        recoveries = [("noise", a, b, c), ("jump", c, c, c + task["jump_steps"])]
    d = amp * np.sin((n + phase) / div) ** power
    return TaskData("sine", d[:, None], u[:, None], 0, free_run_steps(task, esn),
                    tuple(windows), tuple(recoveries))
