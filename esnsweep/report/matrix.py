"""The reproduction matrix: each checkable expectation of a study under each reading of the
papers' open choices, from the results of the suites in ``sweeps/reproduction/<study>/``.

A *suite* is a sweep file whose ``hydra.sweeper.suite`` lists the sweeps it runs (see
:func:`esnsweep.runtime.plan.plan`); ``esnsweep -m sweep=reproduction/<study>/<choice>`` runs
it. Its *readings* are the values of the keys its ``hydra.sweeper.params`` sweep (a comma
list: ``grid.noise_level: 1e-4,1e-3`` gives two readings, ``grid.noise_level=0.0001`` and
``grid.noise_level=0.001``); a suite that sweeps nothing is one reading named after its file
(``proposal``: esnsweep's proposal, the matrix's first column). A study may add readings
derived from the proposal's rows without computing anything (e.g. another error measure).

Every cell is the study's verdict on the reading's rows (``Reproduction.verdicts``), its
deciding figure (the first failing clause's number, else the first clause's) and the
uncertainty of both: ``resamples`` bootstrap resamples of the networks within each grid cell
(seeded), giving a 95 % percentile interval of the figure and the share of resamples in
which the verdict is "reproduced". The matrix is written as parquet (one row per
expectation and reading) and rendered as ``index.html`` beside it; pandas and matplotlib
only, no JAX (a study's ``prepare`` may replay networks, which imports it lazily).
"""

from __future__ import annotations

import dataclasses
import hashlib
import html
import json
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from esnsweep.report.expectations import RESULT

DEFAULT_OUT = Path("reports") / "reproduction"
PROPOSAL = "proposal"
CELL_AXES = ("spectral_radius", "connectivity", "feedback_range", "n_units", "input_scaling",
             "noise_level", "leak_rate", "ridge", "input_bias")


@dataclasses.dataclass(frozen=True)
class Reproduction:
    """A study's part of the matrix.

    ``verdicts(rows, extra, rng) -> [(row_key, Expectation)]``: every expectation the rows of
    one reading answer (``row_key`` names the expectation and the part of the study it is
    judged on, e.g. ``"E-A4 set 2"``); ``rng`` is None for the measured verdict and a
    Generator for a bootstrap resample of ``extra`` (the rows come resampled already).
    ``prepare(rows, cache, folders) -> extra``: what the verdicts need beyond the rows
    (replays, other learners), computed once per reading and cached in the folder ``cache``
    (``folders``: the reading's results folders, whose report caches it may reuse). ``derived``: readings made
    from the proposal's rows, ``(label, rows -> rows)``. ``notes``: per expectation id, what
    the papers leave open that could decide it (shown under its row, after the figures the
    matrix computed): a text that states no result, or a function of the row's matrix rows
    returning text computed from their figures. ``columns``: the
    columns the verdicts read (the bootstrap resamples only these; empty = every column).
    ``row_columns``: the columns the matrix reads of every row for the verdicts, ``prepare``
    and ``derived`` (None: every column); with them ``prepare`` gets a fourth argument,
    ``whole(rows)``: the whole rows of some of the reading's rows (the networks it replays),
    read from the parts that hold them (:class:`esnsweep.report.source.Results`).
    """

    verdicts: Callable
    prepare: Callable | None = None
    derived: tuple = ()
    notes: dict = dataclasses.field(default_factory=dict)
    columns: tuple = ()
    row_columns: tuple | None = None


@dataclasses.dataclass
class Job:
    overrides: list[str]
    folder: Path
    networks: int
    select: dict  # grid column -> value: this reading's rows of the folder


@dataclasses.dataclass
class Reading:
    study: str
    suite: str
    choice: str
    label: str
    jobs: list[Job]

    @property
    def command(self) -> str:
        return f"esnsweep -m sweep={self.suite}"


def suites(study: str | None = None) -> list[str]:
    """The suite names under ``sweeps/reproduction/`` (of one study folder)."""
    from esnsweep.runtime.config import available_sweeps

    prefix = "reproduction/" + (f"{study}/" if study else "")
    return [s for s in available_sweeps() if s.startswith(prefix)]


def _override_value(overrides: list[str], key: str) -> str | None:
    for o in overrides:
        if o.split("=", 1)[0] == key:
            return o.split("=", 1)[1]
    return None


def readings(suite: str) -> list[Reading]:
    """The readings of one suite, with the results folder of each of its jobs."""
    from omegaconf import OmegaConf

    from esnsweep.runtime.plan import GRID_AXIS_KEYS, plan
    from esnsweep.runtime import config as config_mod
    from esnsweep.runtime import jobs

    composed = config_mod.compose([f"sweep={suite}"])
    lines = OmegaConf.select(composed, "hydra.sweeper.suite")
    if not lines:
        raise config_mod.ConfigError(f"sweep={suite} is not a suite (no hydra.sweeper.suite)")
    params = dict(OmegaConf.to_container(OmegaConf.select(composed, "hydra.sweeper.params")
                                         or {}))
    swept = {k: [v.strip() for v in str(val).split(",")] for k, val in params.items()
             if "," in str(val)}
    choice = suite.split("/")[-1]
    study = suite.split("/")[1]
    out: dict[str, Reading] = {}
    for overrides in plan([f"{k}={v}" for k, v in params.items()], None, list(lines)):
        cfg = config_mod.validate(config_mod.compose(overrides), overrides)
        grid_values = {k: vs for k, vs in swept.items() if k in GRID_AXIS_KEYS}
        combos = [dict(zip(grid_values, c)) for c in _product(list(grid_values.values()))]
        per_combo = jobs.kind_of(cfg).total(cfg) // max(1, len(combos))
        for combo in combos:
            parts = []
            for key in swept:
                value = combo[key] if key in combo else _override_value(overrides, key)
                parts.append(f"{key}={value}")
            label = " ".join(parts) if parts else choice
            select = {k.split(".", 1)[1]: float(v) for k, v in combo.items()}
            out.setdefault(label, Reading(study, suite, choice, label, [])).jobs.append(
                Job(overrides, cfg.output_dir, per_combo, select))
    return list(out.values())


def _product(lists):
    import itertools

    return list(itertools.product(*lists)) if lists else [()]


def load(reading: Reading, columns=None):
    """``(rows, whole)``: the reading's rows from every job's folder (``columns`` of them, and
    those a cell is keyed by; None: every column) and the function that gives whole rows of
    some of them; None while a job is incomplete."""
    from esnsweep.report.source import SOURCE, Results
    from esnsweep.runtime import store

    for job in reading.jobs:
        folder = Path(job.folder)
        if not folder.is_dir() or not store.read_index(folder)["rows"]:
            return None
    results = Results([job.folder for job in reading.jobs])
    keys = {c for job in reading.jobs for c in job.select}
    rows = results.table(None if columns is None else [
        *columns, *keys, "sweep_name", "scheme", "task_config", *CELL_AXES])
    source = rows[SOURCE].to_numpy() if SOURCE in rows.columns else np.zeros(len(rows), int)
    frames = []
    for k, job in enumerate(reading.jobs):
        df = rows[source == k]
        for column, value in job.select.items():
            df = df[np.isclose(df[column].to_numpy(float), value)]
        if len(df) < job.networks:
            return None
        frames.append(df)
    return (frames[0] if len(frames) == 1 else pd.concat(frames)), results.whole


def resample(rows: pd.DataFrame, rng: np.random.Generator) -> pd.DataFrame:
    """The networks of every grid cell (sweep, scheme, swept values and task, where the rows
    carry it) drawn with replacement, so each cell keeps its size."""
    keys = ["sweep_name", "scheme", *[a for a in (*CELL_AXES, "task_config")
                                      if a in rows.columns]]
    cell = rows.groupby(keys, sort=False, dropna=False).ngroup().to_numpy()
    order = np.argsort(cell, kind="stable")
    sizes = np.bincount(cell)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    c = cell[order]
    pick = order[starts[c] + np.floor(rng.random(len(c)) * sizes[c]).astype(int)]
    return rows.iloc[pick].reset_index(drop=True)


def resample_units(df: pd.DataFrame, groups: list[str], unit: str | None,
                   rng: np.random.Generator) -> pd.DataFrame:
    """Within each group of ``groups``, its units (all rows of one ``unit`` value, e.g. a
    replayed network or a controller's tries; None: single rows) drawn with replacement;
    each drawn copy gets its own unit number, so a unit drawn twice counts twice."""
    frames = []
    number = 0
    for _, g in (df.groupby(groups, sort=False, dropna=False) if groups else [(None, df)]):
        if unit is None:
            frames.append(g.iloc[rng.integers(0, len(g), len(g))])
            continue
        by = dict(tuple(g.groupby(unit, sort=True)))
        ids = list(by)
        for j in rng.integers(0, len(ids), len(ids)):
            frames.append(by[ids[j]].assign(**{unit: number}))
            number += 1
    return pd.concat(frames, ignore_index=True)


def cached(path: Path, compute) -> pd.DataFrame:
    """The table at ``path``, or ``compute()`` written there (atomically) and returned."""
    from esnsweep.runtime.store import atomic_write

    path = Path(path)
    if path.is_file():
        return pd.read_parquet(path)
    df = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda f: df.to_parquet(f, index=False))
    return df


def part_of(study_name: str) -> Reproduction | None:
    """A study's part of the matrix (a study may hand it over lazily: its verdicts import
    SciPy)."""
    from esnsweep.runtime import studies

    part = studies.get(study_name).reproduction
    return part() if part is not None and not isinstance(part, Reproduction) else part


def _is_text(column: pd.Series) -> bool:
    if str(column.dtype).startswith(("str", "string")):
        return True
    values = column.dropna()
    return column.dtype == object and len(values) > 0 and isinstance(values.iloc[0], str)


def _digest(rows: pd.DataFrame) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(rows["network_id"].to_numpy()).tobytes())
    h.update(np.ascontiguousarray(rows[[c for c in ("nrmse", "test_mse") if c in rows]]
                                  .to_numpy(float)).tobytes())
    return h.hexdigest()[:16]


def cells(reading_label: str, rows: pd.DataFrame, part: Reproduction, cache: Path,
          resamples: int, seed: int = 0, folders: tuple = (), whole=None) -> list[dict]:
    """Every expectation's cell of one reading (see the module docstring); ``whole``: as
    :func:`load` gives it."""
    extra = None
    if part.prepare is not None:
        folder = cache / _digest(rows)
        folder.mkdir(parents=True, exist_ok=True)
        extra = (part.prepare(rows, folder, tuple(folders)) if part.row_columns is None
                 else part.prepare(rows, folder, tuple(folders), whole))
    if part.columns:
        rows = rows[[c for c in part.columns if c in rows.columns]]
    # Text columns as categories: the verdicts' set() and groupby over them stay cheap.
    rows = rows.astype({c: "category" for c in rows.columns if _is_text(rows[c])})
    measured = part.verdicts(rows, extra, None)
    rng = np.random.default_rng(seed)
    boot: dict[str, list[tuple[bool | None, float | None]]] = {k: [] for k, _ in measured}
    deciding = {k: e.figure() for k, e in measured}
    for _ in range(resamples):
        found = dict(part.verdicts(resample(rows, rng), extra, rng))
        for key, e in measured:
            b = found.get(key)
            value = None
            if b is not None and deciding[key] is not None:
                value = next((v for label, _, v in b.figures if label == deciding[key][0]),
                             None)
            boot[key].append((None if b is None else b.reproduced, value))
    out = []
    for key, e in measured:
        fig = deciding[key]
        values = np.array([v for _, v in boot[key] if v is not None and np.isfinite(v)])
        verdicts = [r for r, _ in boot[key] if r is not None]
        out.append({
            "row": key, "expectation_id": e.id, "expectation": e.text,
            "reading": reading_label, "result": RESULT[e.reproduced], "measured": e.measured,
            "figure_clause": None if fig is None else fig[0],
            "figure": None if fig is None else fig[1],
            "figure_low": float(np.quantile(values, 0.025)) if len(values) else None,
            "figure_high": float(np.quantile(values, 0.975)) if len(values) else None,
            "reproduced_share": float(np.mean(verdicts)) if verdicts else None,
            "resamples": len(verdicts),
            # Every answerable clause of the measured verdict: [label, holds, figure].
            "clauses": json.dumps([[label, holds, None if v is None or not np.isfinite(v)
                                    else float(v)] for label, holds, v in e.figures]),
            "networks": len(rows),
        })
    return out


def build(study_name: str, resamples: int = 100, out: Path = DEFAULT_OUT,
          log=print) -> pd.DataFrame:
    """The matrix of one study: every reading of every suite (cells "not run" where a suite's
    results are missing, with the command that computes them)."""
    part = part_of(study_name)
    if part is None:
        raise ValueError(f"study {study_name!r} has no reproduction matrix")
    cache = Path(out) / ".cache" / study_name
    rows_out: list[dict] = []
    all_readings = [r for s in suites(study_name) for r in readings(s)]
    all_readings.sort(key=lambda r: (r.choice != PROPOSAL, r.suite, r.label))
    proposal_rows = proposal_whole = None
    for r in all_readings:
        loaded = load(r, part.row_columns)
        rows, whole = loaded if loaded is not None else (None, None)
        base = {"study": study_name, "choice": r.choice, "suite": r.suite,
                "command": r.command, "folders": json.dumps([str(j.folder) for j in r.jobs])}
        if rows is None:
            log(f"esnsweep-matrix: {r.label}: not run ({r.command})")
            rows_out.append({**base, "reading": r.label, "result": "not run"})
            continue
        log(f"esnsweep-matrix: {r.label}: {len(rows):,} networks")
        if r.choice == PROPOSAL:
            proposal_rows, proposal_whole = rows, whole
        rows_out += [{**base, **c} for c in cells(r.label, rows, part, cache, resamples,
                                                  folders=[j.folder for j in r.jobs],
                                                  whole=whole)]
    for label, derive in part.derived:
        base = {"study": study_name, "choice": "metric", "suite": f"reproduction/{study_name}/"
                f"{PROPOSAL}", "command": f"esnsweep -m sweep=reproduction/{study_name}/"
                f"{PROPOSAL}", "folders": "[]"}
        if proposal_rows is None:
            rows_out.append({**base, "reading": label, "result": "not run"})
            continue
        log(f"esnsweep-matrix: {label} (from the proposal's networks)")
        rows_out += [{**base, **c} for c in cells(label, derive(proposal_rows), part, cache,
                                                  resamples, whole=proposal_whole)]
    return pd.DataFrame(rows_out)


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return ""
    return f"{v:.3g}"


MARK = {"reproduced": ("&#10003;", "#dff0d8"), "not reproduced": ("&#10007;", "#f2dede"),
        "not answerable": ("&ndash;", "#eeeeee"), "not run": ("not run", "#ffffff")}


def render(matrix: pd.DataFrame, out: Path, notes: dict[str, dict] | None = None) -> Path:
    """``index.html`` of the matrix (one table per study: a row per expectation, a column per
    reading) and its paragraph per row."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    notes = notes or {}
    parts = ["<!doctype html><meta charset='utf-8'><title>esnsweep reproduction matrix</title>",
             # Readable at 1,400 px: a fixed layout shares the width among the columns and
             # wraps inside cells; headers and the first column stay in view while scrolling.
             "<style>body{font-family:sans-serif;max-width:1400px;margin:1em auto;font-size:13px;"
             "padding:0 8px}.scroll{max-height:88vh;overflow:auto;border:1px solid #bbb}"
             "table{border-collapse:separate;border-spacing:0;table-layout:fixed;width:100%}"
             "td,th{border:1px solid #ddd;padding:3px 5px;vertical-align:top;"
             "overflow-wrap:anywhere}th{background:#f4f4f4;position:sticky;top:0;z-index:2}"
             "th:first-child{left:0;z-index:3;width:26%}td:first-child{position:sticky;left:0;"
             "background:#fff;z-index:1}.f{font-size:11px;color:#333}"
             "p.row{margin:.3em 0 .9em 0}dl.legend{display:grid;grid-template-columns:auto 1fr;"
             "gap:1px 10px;font-size:12px}dl.legend dt{font-weight:bold}dl.legend dd{margin:0}"
             "</style>",
             "<h1>Reproduction matrix</h1>",
             "<p>Each expectation of the docs' science pages (rows) under each reading of "
             "the papers' open choices (columns; <code>proposal</code> = esnsweep's proposal, "
             "the studies' "
             "defaults). A cell: &#10003; reproduced, &#10007; not reproduced, &ndash; not "
             "answerable from that reading; below it the deciding figure (the first failing "
             "clause's number, else the first clause's) with its bootstrap 95 % interval, and "
             "the share of bootstrap resamples (networks redrawn within each grid cell) in "
             "which the verdict is &#10003;. Hover a cell for every clause, a column's "
             "title for its reading. Inputs: <code>matrix.parquet</code> beside this page; a "
             "legend above each table names each column's reading and the command that "
             "computes it.</p>"]
    for column in ("row", "expectation", "expectation_id", "figure_clause", "figure",
                   "figure_low", "figure_high", "reproduced_share", "resamples", "measured"):
        if column not in matrix.columns:
            matrix = matrix.assign(**{column: None})
    for study, m in matrix.groupby("study", sort=False):
        parts.append(f"<h2>{html.escape(str(study))}</h2>")
        readings_order = list(dict.fromkeys(m["reading"].astype(str)))
        rows_order = sorted(dict.fromkeys(m["row"].dropna()), key=_natural)
        short = short_labels(readings_order)
        head = "".join(f"<th title='{html.escape(str(r))}'>{html.escape(short[r])}</th>"
                       for r in readings_order)
        commands = dict(m.drop_duplicates("reading")[["reading", "command"]]
                        .itertuples(index=False))
        parts.append("<p>Columns and the commands that compute them:</p><dl class='legend'>"
                     + "".join(f"<dt>{html.escape(short[r])}</dt><dd>{html.escape(str(r))}"
                               ": <code>"
                               f"{html.escape(str(commands.get(r, '')))}</code></dd>"
                               for r in readings_order) + "</dl>")
        parts.append(f"<div class='scroll'><table><tr><th>expectation</th>{head}</tr>")
        by = {(r["row"], r["reading"]): r for r in m.to_dict("records") if pd.notna(r.get("row"))}
        not_run = set(m.loc[m["result"] == "not run", "reading"])
        for row in rows_order:
            text = m.loc[m["row"] == row, "expectation"].iloc[0]
            cells_html = []
            for reading in readings_order:
                c = by.get((row, reading))
                result = "not run" if reading in not_run else (c["result"] if c else None)
                if result is None:
                    cells_html.append("<td></td>")
                    continue
                mark, colour = MARK[result]
                fig = ""
                if c and c.get("figure_clause") and pd.notna(c.get("figure")):
                    fig = (f"<div class='f'>{html.escape(str(c['figure_clause']))}: "
                           f"{_fmt(c['figure'])} [{_fmt(c['figure_low'])}, "
                           f"{_fmt(c['figure_high'])}]</div>")
                share = ""
                if c and pd.notna(c.get("reproduced_share")):
                    share = (f"<div class='f'>&#10003; in {c['reproduced_share']:.0%} of "
                             f"{int(c['resamples'])}</div>")
                title = html.escape(str(c["measured"])) if c else ""
                cells_html.append(f"<td style='background:{colour}' title='{title}'>{mark}"
                                  f"{fig}{share}</td>")
            parts.append(f"<tr><td><b>{html.escape(str(row))}</b><div class='f'>"
                         f"{html.escape(str(text))}</div></td>{''.join(cells_html)}</tr>")
        parts.append("</table></div>")
        parts.append("<h3>What decides each expectation</h3>")
        for row in rows_order:
            parts.append(f"<p class='row'><b>{html.escape(str(row))}.</b> "
                         f"{html.escape(decides(m, row, (notes.get(study) or {})))}</p>")
    page = out / "index.html"
    page.write_text("\n".join(parts), encoding="utf-8")
    return page


SHORT = 12


def short_labels(readings: list[str]) -> dict[str, str]:
    """A column title per reading: the reading itself when it has at most ``SHORT``
    characters (``proposal``, ``ridge``), else ``R1``, ``R2``, ... in column order (the
    legend above the table spells each out)."""
    out, k = {}, 0
    for r in readings:
        r = str(r)
        if len(r) <= SHORT:
            out[r] = r
        else:
            k += 1
            out[r] = f"R{k}"
    return out


def _natural(key: str):
    """E-A2 before E-A10; E-C2a before E-C2b."""
    import re

    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(key))]


def decides(m: pd.DataFrame, row: str, notes: dict) -> str:
    """One paragraph, computed from the matrix: under which readings the row is reproduced,
    the clause and figure that decide it under the proposal and its bootstrap share, each
    clause that fails under some reading (where, with its figure there); then the study's
    note on what the papers leave open (a text, or a function of the row's matrix rows)."""
    sub = m[m["row"] == row]
    yes = list(sub.loc[sub["result"] == "reproduced", "reading"])
    no = list(sub.loc[sub["result"] == "not reproduced", "reading"])
    eid = sub["expectation_id"].iloc[0]
    text = []
    if yes and no:
        text.append(f"Reproduced under {', '.join(yes)}; not under {', '.join(no)}.")
    elif yes:
        text.append(f"Reproduced under every reading run ({', '.join(yes)}).")
    elif no:
        text.append(f"Not reproduced under any reading run ({', '.join(no)}).")
    else:
        text.append("Not answerable from any reading run.")
    prop = sub[sub["reading"] == PROPOSAL]
    if len(prop) and pd.notna(prop["figure_clause"].iloc[0]):
        p = prop.iloc[0]
        text.append(f"Under the proposal it is decided by \"{p['figure_clause']}\" "
                    f"({_fmt(p['figure'])}, 95 % [{_fmt(p['figure_low'])}, "
                    f"{_fmt(p['figure_high'])}]).")
    if len(prop) and pd.notna(prop["reproduced_share"].iloc[0]):
        p = prop.iloc[0]
        text.append(f"Its verdict holds in {p['reproduced_share']:.0%} of "
                    f"{int(p['resamples'])} bootstrap resamples.")
    text += clause_lines(sub)
    note = notes.get(eid)
    if note is not None:
        note = note(sub) if callable(note) else note
        if note:
            text.append(note)
    return " ".join(text)


def clause_lines(sub: pd.DataFrame) -> list[str]:
    """Per clause that fails under some reading of ``sub`` (one row's matrix rows): the
    readings where it fails and where it holds, each with the clause's figure there."""
    if "clauses" not in sub.columns:
        return []
    fails: dict[str, list[str]] = {}
    holds: dict[str, list[str]] = {}
    for reading, clauses in sub[["reading", "clauses"]].itertuples(index=False):
        if not isinstance(clauses, str):
            continue
        for label, ok, value in json.loads(clauses):
            entry = str(reading) + (f" ({_fmt(value)})" if value is not None else "")
            (holds if ok else fails).setdefault(label, []).append(entry)
    return [f"\"{label}\" fails under {', '.join(where)}"
            + (f"; holds under {', '.join(holds[label])}." if label in holds else ".")
            for label, where in fails.items()]


def write(matrix: pd.DataFrame, out: Path) -> Path:
    """``matrix.parquet`` (atomically), one row per expectation and reading."""
    from esnsweep.runtime.store import atomic_write

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "matrix.parquet"
    atomic_write(path, lambda p: matrix.to_parquet(p, index=False))
    return path


def notes(study_names: list[str]) -> dict[str, dict]:
    """Each study's notes per expectation id (its ``Reproduction.notes``)."""
    out = {}
    for name in study_names:
        part = part_of(name)
        out[name] = dict(part.notes) if part is not None else {}
    return out
