"""Motor primitives (docs/science/motor.md): output-feedback ESNs without input learn the joint-
or task-space trajectory of a simulated 3-segment planar arm drawing a figure eight.

``task.scheme`` picks the coding (``task_abs``, ``task_rel``, ``joint_abs``, ``joint_rel``);
the rows are grouped by it in reports, whose sections replay the best network of each coding
on the arm and test the generalisation to displaced start postures (§A8).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import List

from omegaconf import MISSING

from esnsweep.runtime.checks import ConfigError, choice, integer, is_number, number, number_list
from esnsweep.runtime.studies import Study
from esnsweep.studies.motor.arm import NORMALISATIONS, SCHEMES


@dataclass
class MotorPrimitivesTask:
    name: str = "motor_primitives"
    scheme: str = MISSING
    normalisation: str = MISSING
    samples_per_loop: int = MISSING
    center: List[float] = MISSING
    half_width: float = MISSING
    half_height: float = MISSING
    segment_lengths: List[float] = MISSING
    end_orientation: float = MISSING
    elbow: int = MISSING


def check(t: dict, esn: dict, grid: dict) -> None:
    choice("task.scheme", t["scheme"], SCHEMES)
    choice("task.normalisation", t["normalisation"], ("default",) + NORMALISATIONS)
    p = integer("task.samples_per_loop", t["samples_per_loop"], low=4)
    center = number_list("task.center", t["center"], what="two finite numbers (px)",
                         unique=False)
    if len(center) != 2:
        raise ConfigError(f"task.center={t['center']!r} must have exactly 2 values (x, y)")
    number("task.half_width", t["half_width"], low=0, low_open=True, what="a number > 0 (px)")
    number("task.half_height", t["half_height"], low=0, low_open=True, what="a number > 0 (px)")
    lengths = t["segment_lengths"]
    if not isinstance(lengths, list) or len(lengths) != 3:
        raise ConfigError(
            f"task.segment_lengths={lengths!r} must be a list of 3 segment lengths (px)")
    for v in lengths:
        if not is_number(v) or v <= 0:
            raise ConfigError(f"task.segment_lengths value {v!r} must be a number > 0 (px)")
    number("task.end_orientation", t["end_orientation"], what="an angle in radians")
    if t["elbow"] not in (-1, 1) or isinstance(t["elbow"], bool):
        raise ConfigError(f"task.elbow={t['elbow']!r} must be -1 or 1")
    if esn["test"] < p:
        raise ConfigError(f"esn.test={esn['test']} is shorter than one loop "
                          f"(task.samples_per_loop={p}); allowed: test >= samples_per_loop")


def build(task: dict, esn: dict, seed: int):
    from esnsweep.studies.motor.task import build as build_task

    return build_task(task, esn, seed)


def columns(task: dict, data) -> dict:
    """The coding's resolved normalisation and the figure and arm geometry, on every row."""
    return {
        "normalisation": data.extra.normalisation,
        "samples_per_loop": int(task["samples_per_loop"]),
        "figure_center_x": float(task["center"][0]),
        "figure_center_y": float(task["center"][1]),
        "figure_half_width": float(task["half_width"]),
        "figure_half_height": float(task["half_height"]),
        "segment_lengths": [float(v) for v in task["segment_lengths"]],
        "end_orientation": float(task["end_orientation"]),
        "elbow": int(task["elbow"]),
    }


def sections(df, out, cache, options):
    from esnsweep.studies.motor.report import sections as motor_sections

    return motor_sections(df, out, cache, options)


def expectations(df, report_dir=None):
    """The §A11 verdicts; with the posture test's results of this report (E-A8, E-A12)."""
    import pandas as pd

    from esnsweep.studies.motor.expectations import check as motor_checks

    gen = None
    if report_dir is not None and (Path(report_dir) / "generalisation.parquet").is_file():
        gen = pd.read_parquet(Path(report_dir) / "generalisation.parquet")
    return motor_checks(df, gen)


# The paper's three sets (docs/science/motor.md §A9; sweeps/motor_primitives/set*.yaml) and the axes
# their figures sweep: a sweep is judged against the paper when its values of these axes are
# a set's (other readings: noise, readout, normalisation, samples per loop, replicates).
PAPER_SETS = ("motor_primitives/set1", "motor_primitives/set2", "motor_primitives/set3")
PAPER_AXES = ("spectral_radius", "connectivity", "feedback_range", "n_units")


def _paper_grid(name: str) -> dict | None:
    from omegaconf import OmegaConf

    from esnsweep.runtime.config import SWEEP_DIR

    try:
        return OmegaConf.to_container(OmegaConf.load(SWEEP_DIR / f"{name}.yaml"))["grid"]
    except (OSError, KeyError, TypeError):
        return None


def applies(df):
    """The rows of the paper's sets (``sweep_name`` a set, or its regularised variant, with
    the set's values of every swept axis) and a note naming the sweeps that are none."""
    keep, others = [], []
    names = df["sweep_name"]
    for name in sorted(names.unique()):
        paper = str(name).replace("/regularised/", "/")
        grid = _paper_grid(paper) if paper in PAPER_SETS else None
        if grid is None:
            others.append(f"{name} is none of the paper's three sets")
            continue
        mine = names == name
        off = [a for a in PAPER_AXES if sorted(df.loc[mine, a].unique().tolist())
               != sorted(set(map(float, grid[a])))]
        if off:
            others.append(f"{name} sweeps other values of {', '.join(off)} than the paper's "
                          f"{paper.rsplit('/', 1)[1]}")
            continue
        keep.append(name)
    note = None
    if others:
        note = ("The motor paper's expectations (E-A1 to E-A13) are about its three sets: "
                "sweep=motor_primitives/set1, set2 and set3 (or a reading of one, with other "
                "state noise, readout, normalisation, samples per loop or replicates); "
                + "; ".join(others) + ", so " + ("its rows are" if len(others) == 1 and
                                                 not keep else "those rows are")
                + " not judged here.")
    kept = names.isin(keep)
    # All of them: the table itself (a report of millions of rows copies nothing here).
    return (df if kept.all() else df[kept]), note


def _reproduction():
    from esnsweep.studies.motor.matrix import REPRODUCTION

    return REPRODUCTION


STUDY = Study(
    name="motor_primitives",
    schema=MotorPrimitivesTask,
    build=build,
    check=check,
    label=lambda task, esn: task["scheme"],
    label_key="task.scheme",
    applies=applies,
    columns=columns,
    metric="nrmse",
    metric_title="NRMSE (eq. 4)",
    # (sweep, scheme) -> the paper's box-plot figure; "range1e5": its 5-decade version.
    figures={
        ("motor_primitives/set1", "task_rel"): 2,
        ("motor_primitives/set2", "task_rel"): 3,
        ("motor_primitives/set2", "joint_rel"): 5,
        ("motor_primitives/set2", "joint_abs"): 6,
        ("motor_primitives/set3", "joint_abs"): 8,
        ("motor_primitives/set3", "joint_abs", "range1e5"): 9,
    },
    sections=sections,
    expectations=expectations,
    # The verdicts and sections read the rows' NRMSE, status, scheme and axes; the replays
    # read whole rows (options["whole_rows"]).
    report_columns=("nrmse",),
    reproduction=_reproduction,
)
