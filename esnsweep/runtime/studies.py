"""The study registry: every study (a value of ``task.name``) is one :class:`Study` object.

The core never sees a study (it gets a :class:`~esnsweep.core.taskdata.TaskData`); the run
layer and the generic report reach a study only through this registry, so adding one is a
folder under ``esnsweep/studies/`` (or any installed package) that defines a ``Study``, plus
one line in ``pyproject.toml``::

    [project.entry-points."esnsweep.studies"]
    my_task = "my_package.my_study:STUDY"

and its config values (``configs/task/my_task.yaml`` starting with ``defaults: [base_my_task,
_self_]``, sweep files in ``sweeps/``, or both in a folder given with ``--config-dir``).
:func:`load` imports every registered study once: the entry points, then the modules named in
``$ESNSWEEP_STUDIES`` (``module:ATTRIBUTE`` items separated by commas, for a study that is no
installed package: ``ESNSWEEP_STUDIES=my_study:STUDY PYTHONPATH=~/code esnsweep ...``);
:func:`register` adds one by hand (tests, notebooks). A study module must import quickly and
never import JAX at module level: the parent of the worker processes loads every study.

Rerun lines (``esnsweep-best``, the report's provenance, "resume with") carry what a study
found by neither entry point nor package needs: :func:`rerun_environment`.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import sys
from importlib import metadata
from pathlib import Path
from typing import Callable

import pandas as pd

from esnsweep.core.taskdata import TaskData
from esnsweep.runtime.checks import ConfigError, range_text

ENTRY_POINTS = "esnsweep.studies"
STUDIES_ENV = "ESNSWEEP_STUDIES"


def _nothing(*args) -> None:
    return None


def _no_columns(task: dict, data: TaskData) -> dict:
    return {}


def _unchanged(df: pd.DataFrame) -> pd.DataFrame:
    return df


@dataclasses.dataclass(frozen=True)
class Study:
    """What the engine, the run layer and the report need from one study.

    ``build(task, esn, seed) -> TaskData`` makes its sequences; ``check(task, esn, grid)``
    refuses values a type cannot express (raise ``esnsweep.runtime.config.ConfigError`` with one
    line); ``label(task, esn)`` is the row's ``scheme`` column (how reports group its
    networks) and ``label_key`` the config key it comes from, if any (``task.scheme``): jobs
    of a multirun that differ only in it share one report; ``columns(task, data)`` are constant
    columns of its rows, ``derived(rows)`` adds columns computed from the others. ``metric``
    is the headline metric of its reports. ``own_phases``: the task fixes washout, sampling
    and test itself (``esn.*`` phases unused). ``figures`` maps (sweep_name, label) to the
    paper's figure number. ``sections(df, out, cache, options) -> [html]`` and
    ``expectations(df, report_dir) -> [Expectation]`` are its report sections and checks
    (``report_dir``: the report folder, where the sections left their tables).
    ``reproduction`` is its part of the reproduction matrix (an
    ``esnsweep.report.matrix.Reproduction``, or a function returning one: verdicts of the
    readings run by the suites in ``sweeps/reproduction/<study>/``), or None.
    """

    name: str
    schema: type
    build: Callable[[dict, dict, int], TaskData]
    check: Callable[[dict, dict, dict], None] = _nothing
    label: Callable[[dict, dict], str] = lambda task, esn: task["name"]
    label_key: str | None = None
    columns: Callable[[dict, TaskData], dict] = _no_columns
    derived: Callable[[pd.DataFrame], pd.DataFrame] = _unchanged
    # ``derived_note(task)``: what ``derived`` does when it takes long enough to say so on
    # the progress bar, else None.
    derived_note: Callable[[dict], str | None] = lambda task: None
    metric: str = "test_mse"
    metric_title: str = "test MSE"
    own_phases: bool = False
    figures: dict = dataclasses.field(default_factory=dict)
    sections: Callable[[pd.DataFrame, Path, Path, dict], list[str]] | None = None
    # ``report_columns``: the columns that ``sections``, ``expectations``, ``applies`` and
    # ``headline`` read from the report's table, besides those every report reads
    # (esnsweep.report.render.REPORT_COLUMNS: the axes, the status, the headline metric,
    # ...); None: every column. The table holds these for every row; whole rows of the
    # networks a section replays come from ``options["whole_rows"](rows)``. A report of
    # millions of rows fits in memory only with the columns named (docs/at-scale.md).
    report_columns: tuple | None = None
    expectations: Callable[[pd.DataFrame, Path], list] | None = None
    reproduction: object | None = None
    # ``identity_task(task)``: the part of the task config that determines the results (the
    # results folder's identity); keys a setting leaves unread drop out, so changing them
    # does not make a finished folder refuse to resume.
    identity_task: Callable[[dict], dict] = lambda task: task
    # ``applies(rows) -> (rows, note)``: the rows a paper's expectations are about (its own
    # sweeps, or readings of them), and why the others are not judged (None: all are).
    applies: Callable[[pd.DataFrame], tuple] = lambda rows: (rows, None)
    # ``headline(task, rows) -> (column, title, higher_is_better)``: the report's metric for
    # this task's rows (None: ``metric``, ``metric_title``, lower is better).
    headline: Callable[[dict, pd.DataFrame | None], tuple] | None = None
    # ``summary(data) -> str``: one line on what the task read, for a dry run (None: none).
    summary: Callable[[object], str] | None = None
    # ``folder_text(key, value) -> str | None``: how an override of ``task.<key>`` reads in
    # a results folder's name (None: as written), e.g. a data file with its digest.
    folder_text: Callable[[str, object], str | None] | None = None

    def headline_of(self, task: dict, rows: pd.DataFrame | None = None) -> tuple[str, str, bool]:
        return self.headline(task, rows) if self.headline else (self.metric,
                                                                self.metric_title, False)


_STUDIES: dict[str, Study] = {}
# name -> "module:ATTRIBUTE" of a study no entry point provides (what a rerun must load).
_SOURCES: dict[str, str] = {}
_LOADED = False


class StudyImportError(ConfigError):
    """``$ESNSWEEP_STUDIES`` names a module or object that cannot be loaded (one line)."""


_LOAD_ERROR: list[StudyImportError] = []


def _locate(study: Study) -> str | None:
    """``module:ATTRIBUTE`` under which ``study`` is importable, if one of its functions'
    modules holds it (a study registered by hand from a module of its own)."""
    for fn in (study.build, study.schema):
        module = sys.modules.get(getattr(fn, "__module__", ""))
        for attr, value in vars(module or object()).items():
            if value is study:
                return f"{module.__name__}:{attr}"
    return None


def register(study: Study, source: str | None = None) -> Study:
    """Add ``study`` (and its config schema, as ``task/base_<name>`` in Hydra's
    ConfigStore). ``source``: its ``module:ATTRIBUTE`` (found by itself when the study is
    a module's attribute), which rerun lines name in ``$ESNSWEEP_STUDIES``."""
    from hydra.core.config_store import ConfigStore

    _STUDIES[study.name] = study
    located = source or _locate(study)
    if located and not located.startswith("esnsweep."):
        _SOURCES[study.name] = located
    ConfigStore.instance().store(group="task", name=f"base_{study.name}", node=study.schema,
                                 provider="esnsweep")
    return study


def _load_named(item: str) -> Study:
    module_name, _, attr = item.strip().partition(":")
    try:
        obj = getattr(importlib.import_module(module_name), attr or "STUDY")
    except (ImportError, AttributeError) as e:
        raise StudyImportError(
            f"{STUDIES_ENV}={os.environ.get(STUDIES_ENV)!r}: cannot load {item.strip()!r} "
            f"({type(e).__name__}: {e}); allowed: module:ATTRIBUTE items (comma-separated) "
            f"of importable modules (PYTHONPATH)") from None
    if not isinstance(obj, Study):
        raise StudyImportError(f"{STUDIES_ENV}: {item.strip()!r} is a {type(obj).__name__}, "
                               f"not an esnsweep Study")
    return obj


def load() -> dict[str, Study]:
    """Every study registered under the ``esnsweep.studies`` entry points, then those named
    in ``$ESNSWEEP_STUDIES`` (once)."""
    global _LOADED
    if not _LOADED:
        _LOADED = True
        for ep in metadata.entry_points(group=ENTRY_POINTS):
            study = ep.load()
            if study.name not in _STUDIES:
                register(study)
                _SOURCES.pop(study.name, None)  # any esnsweep finds it by its entry point
        for item in filter(str.strip, os.environ.get(STUDIES_ENV, "").split(",")):
            try:
                study = _load_named(item)
            except StudyImportError as e:  # raised where a study is asked for, as one line
                _LOAD_ERROR.append(e)
                continue
            register(study, source=item.strip() if ":" in item else f"{item.strip()}:STUDY")
    return _STUDIES


def _checked() -> dict[str, Study]:
    studies = load()
    if _LOAD_ERROR:
        raise _LOAD_ERROR[0]
    return studies


def load_from(environment: dict) -> None:
    """Register the studies an environment of :func:`rerun_environment` names (its
    ``PYTHONPATH`` put on the module path first), where they can be loaded; quietly
    nothing where they cannot."""
    load()
    path = environment.get("PYTHONPATH")
    if path and path not in sys.path and Path(path).is_dir():
        sys.path.append(path)
    for item in filter(str.strip, str(environment.get(STUDIES_ENV, "")).split(",")):
        try:
            study = _load_named(item)
        except StudyImportError:
            continue
        if study.name not in _STUDIES:
            register(study, source=item.strip())


def rerun_environment(name: str) -> dict[str, str]:
    """The environment a command line needs to find study ``name`` when no entry point
    provides it: ``ESNSWEEP_STUDIES`` (its ``module:ATTRIBUTE``) and, if its module's
    folder is not on the default module path, ``PYTHONPATH``. Empty for the others."""
    load()
    source = _SOURCES.get(name)
    if source is None:
        return {}
    env = {STUDIES_ENV: source}
    module = sys.modules.get(source.split(":")[0])
    top = sys.modules.get(source.split(":")[0].split(".")[0])
    where = getattr(top, "__file__", None) or getattr(module, "__file__", None)
    if where:
        root = Path(where).resolve().parent
        if top is not None and Path(where).name == "__init__.py":
            root = root.parent
        default = {str(Path(p).resolve()) for p in _default_path()}
        if str(root) not in default:
            env["PYTHONPATH"] = str(root)
    return env


def _default_path() -> list[str]:
    """The module path a fresh interpreter of this environment has (site-packages, stdlib)."""
    import site
    import sysconfig

    paths = [sysconfig.get_paths()[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")]
    with_user = paths + [site.getusersitepackages()] + list(site.getsitepackages())
    return [p for p in with_user if p]


def names() -> list[str]:
    return sorted(_checked())


def get(name: str) -> Study:
    """The study of ``task.name`` ``name`` (KeyError naming the registered ones)."""
    studies = _checked()
    if name not in studies:
        raise KeyError(f"task.name={name!r} is not a registered study; registered: "
                       f"{', '.join(sorted(studies))}")
    return studies[name]


def task_data(cfg) -> TaskData:
    """The sequences of a validated sweep config (its study's ``build``)."""
    return get(cfg.task["name"]).build(cfg.task, cfg.esn, cfg.seed)


def check_task(cfg, data) -> None:
    """Values only the task's sequences can judge: an input scaling needs a task with
    inputs (ConfigError, one line)."""
    from esnsweep.core import grid as grid_mod

    if cfg.esn.get("ridge_select") == "validation" and data.objective == "classify":
        raise ConfigError("esn.ridge_select=validation with a classification task; allowed: "
                          "a regression or forecast (esn.ridge_select=none to classify)")
    if data.n_inputs == 0 and grid_mod.extent(cfg.grid, "input_scaling")[1] > 0:
        raise ConfigError(
            f"grid.input_scaling={range_text(cfg.grid['input_scaling'])} but task "
            f"{cfg.task['name']} has no input, so it would change nothing; allowed: 0 "
            f"(grid.input_bias adds a constant input)")


def study_rows(rows: pd.DataFrame, study: Study, cfg, data) -> pd.DataFrame:
    """The engine's rows with the study's columns: ``scheme`` (its label, how reports group
    rows) after ``task``, then its constant columns, then those derived from the others."""
    rows.insert(3, "scheme", study.label(cfg.task, cfg.esn))
    for k, v in study.columns(cfg.task, data).items():
        rows[k] = [v] * len(rows) if isinstance(v, list) else v
    return study.derived(rows)
