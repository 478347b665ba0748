"""Command lines: ``esnsweep`` (the Hydra application of :mod:`esnsweep.app.hydra_app`, with
every Hydra flag), ``esnsweep-report RESULTS [--out DIR]`` and ``esnsweep-matrix [STUDY ...]``.

A user mistake (bad config value, unknown key or sweep, unusable folder) ends with one line
on stderr, ``esnsweep: error: ...``, exit status 2, no traceback and nothing written; an
interrupted run ends with the command that resumes it, exit status 130; a failed worker or
shard job with one line per failure, exit status 1.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from esnsweep.version import __version__

PROG = "esnsweep"


def _fail(msg: str, code: int = 2) -> int:
    print(f"{PROG}: error: {msg}", file=sys.stderr)
    return code


# Hydra 1.3's command-line flags (hydra.main's parser) and the values each takes: 0 (a
# switch), 1, or "?" (an optional value). Written here rather than read from Hydra's private
# parser; tests/test_hydra_app.py compares the two, so a Hydra release that adds a flag fails
# a test instead of a user's command.
HYDRA_FLAGS = {
    ("--help", "-h"): 0, ("--hydra-help",): 0, ("--version",): 0,
    ("--cfg", "-c"): 1, ("--resolve",): 0, ("--package", "-p"): 1, ("--run", "-r"): 0,
    ("--multirun", "-m"): 0, ("--shell-completion", "-sc"): 0, ("--config-path", "-cp"): 1,
    ("--config-name", "-cn"): 1, ("--config-dir", "-cd"): 1, ("--experimental-rerun",): 1,
    ("--info", "-i"): "?",
}
CFG_CHOICES = ("job", "hydra", "all")
INFO_CHOICES = ("all", "config", "defaults", "defaults-tree", "plugins", "searchpath")


def _flags_first(argv: list[str]) -> list[str]:
    """Hydra's flags (with their values) before the overrides: argparse takes overrides only
    before the first flag, so ``esnsweep a=1 -m b=2`` would otherwise refuse ``b=2``.
    Unknown flags and malformed Hydra flags become one line (argparse would print usage).
    Grid axes given a range or a list are set to null first (``config.axis_overrides``)."""
    from esnsweep.runtime.config import ConfigError, axis_overrides

    arity = {flag: n for names, n in HYDRA_FLAGS.items() for flag in names}
    choices = {"--cfg": CFG_CHOICES, "-c": CFG_CHOICES, "--info": INFO_CHOICES,
               "-i": INFO_CHOICES}
    flags, overrides, last, i = [], [], [], 0
    while i < len(argv):
        token = argv[i]
        if not token.startswith("-"):
            overrides.append(token)
            i += 1
            continue
        if token not in arity:
            raise ConfigError(f"argument {token!r} is not an option or a KEY=VALUE override; "
                              f"see {PROG} --help")
        n = arity[token]
        value = argv[i + 1] if i + 1 < len(argv) else None
        if n == "?":  # an optional value: taken only if it is no flag and no override
            take = value is not None and not value.startswith("-") and "=" not in value
        else:
            take = n == 1
            if take and (value is None or value.startswith("-")):
                raise ConfigError(f"argument {token}: expected one argument; see {PROG} --help")
        if take and token in choices and value not in choices[token]:
            raise ConfigError(f"argument {token}: invalid choice: {value!r} (choose from "
                              f"{', '.join(choices[token])}); see {PROG} --help")
        (flags if take or n != "?" else last).extend(argv[i : i + 1 + take])
        i += 1 + take
    return flags + axis_overrides(overrides) + last


def exit_fast(code: int) -> None:
    """End the process with ``code`` once a command is done: the ``atexit`` handlers run
    (logging's final flush among them, Hydra's log files, Ray's shutdown), the standard
    streams are flushed, then ``os._exit``. What that skips is the interpreter's teardown
    of every module and object, which took 1.0-1.4 s after a sweep here (pandas, pyarrow,
    Hydra; JAX's runtime too where this process computed). Every result, index and log is
    written and synced before the command returns. With another thread alive the exit is
    Python's own, which waits for it."""
    import atexit
    import threading

    if threading.active_count() > 1:
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (| head) or a closed stream
            pass
    os._exit(code)


def console(command):
    """The console script of ``command`` (``pyproject.toml``'s ``[project.scripts]``): its
    exit status through :func:`exit_fast`."""

    def run() -> None:
        exit_fast(command())

    return run


def register_sweeper() -> None:
    """Hydra discovers plugins by listing the ``hydra_plugins`` namespace, which an editable
    install (setuptools' import hook) does not expose; registering the class by hand makes
    ``hydra/sweeper=esnsweep`` work however esnsweep was installed (``Plugins.register``,
    Hydra's public API). Hydra 1.4 finds it by its entry point as well.

    The first call scans every installed plugin; hydra-ray-launcher 1.2 registers its
    resolver with the call OmegaConf 2.4 deprecates, a warning on every command that no
    esnsweep user can act on, so that one warning is ignored."""
    import warnings

    from hydra.core.plugins import Plugins

    warnings.filterwarnings("ignore", message=r"register_new_resolver\(\) is deprecated",
                            category=UserWarning)

    from hydra_plugins.esnsweep_sweeper.esnsweep_sweeper import EsnsweepSweeper

    Plugins.instance().register(EsnsweepSweeper)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    from esnsweep import execution
    from esnsweep.app import hydra_app as app
    from esnsweep.runtime import config

    if "--version" in argv:
        import hydra

        print(f"{PROG} {__version__} (Hydra {hydra.__version__})")
        return 0
    try:
        hydra_argv = _flags_first(argv)
    except config.ConfigError as e:
        return _fail(str(e))
    # Hydra prints its own (multi-line) report of an exception and exits 1 unless
    # HYDRA_FULL_ERROR=1; with it set, exceptions reach this function and become one line.
    saved_env, saved_argv = os.environ.get("HYDRA_FULL_ERROR"), sys.argv
    os.environ["HYDRA_FULL_ERROR"] = "1"
    sys.argv = [PROG, *hydra_argv]
    execution.COMMAND = [PROG, *argv]
    register_sweeper()
    try:
        app.hydra_main()
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else _fail(str(e.code)))
    except BrokenPipeError:  # output piped into head & co.: they have seen enough
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print(f"{PROG}: aborted; completed parts are intact. Resume with the same command: "
              f"{shlex.join([PROG, *argv])}", file=sys.stderr)
        return 130
    except Exception as e:
        outcome = app.describe(e)
        if outcome is None:
            raise
        print(outcome[0], file=sys.stderr)
        return outcome[1]
    finally:
        sys.argv = saved_argv
        if saved_env is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = saved_env
    return 0


def report_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="esnsweep-report", description="Render the HTML + PNG report of a results folder."
    )
    parser.add_argument("--version", action="version", version=f"esnsweep-report {__version__}")
    parser.add_argument("results", nargs="+",
                        help="results folder(s) (or part files); several render one report")
    parser.add_argument("--out", default=None, help="report folder (default reports/<sweep>)")
    parser.add_argument("--generalisation-sample", type=int, default=100,
                        help="below-median networks per scheme for the posture test (0 skips)")
    args = parser.parse_args(argv)
    from esnsweep.report import render
    from esnsweep.runtime.store import StoreError

    if args.generalisation_sample < 0:
        print(f"esnsweep-report: error: --generalisation-sample {args.generalisation_sample}: "
              f"allowed: an integer >= 0 (0 skips the posture test)", file=sys.stderr)
        return 2
    try:
        results = args.results[0] if len(args.results) == 1 else args.results
        out = render.render_report(results, args.out, args.generalisation_sample)
    except (FileNotFoundError, ValueError, StoreError) as e:
        print(f"esnsweep-report: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"esnsweep-report: error: cannot write the report: {e.strerror or e} "
              f"({e.filename or args.out})", file=sys.stderr)
        return 2
    print(f"esnsweep-report: report -> {out}")
    return 0


def matrix_main(argv: list[str] | None = None) -> int:
    """``esnsweep-matrix``: the reproduction matrix of the studies' suites (issue 13)."""
    from pathlib import Path

    import pandas as pd

    from esnsweep.report import matrix
    from esnsweep.runtime import studies
    from esnsweep.runtime.config import ConfigError

    with_matrix = [n for n in studies.names() if studies.get(n).reproduction is not None]
    parser = argparse.ArgumentParser(
        prog="esnsweep-matrix",
        description="Render the reproduction matrix (reports/reproduction/index.html and "
                    "matrix.parquet) from the results of the suites in sweeps/reproduction/ "
                    "(run each with esnsweep -m sweep=reproduction/<study>/<choice>).")
    parser.add_argument("studies", nargs="*", metavar="STUDY",
                        help=f"studies (default: all with a matrix: {', '.join(with_matrix)}); "
                             f"the others' rows of an existing matrix.parquet in --out stay")
    parser.add_argument("--version", action="version", version=f"esnsweep-matrix {__version__}")
    parser.add_argument("--out", default=str(matrix.DEFAULT_OUT), help="report folder")
    parser.add_argument("--resamples", type=int, default=100,
                        help="bootstrap resamples per cell (default 100; 0: none)")
    parser.add_argument("--render-only", action="store_true",
                        help="render index.html again from --out's matrix.parquet (no verdicts)")
    args = parser.parse_args(argv)
    if Path(args.out).exists() and not Path(args.out).is_dir():
        print(f"esnsweep-matrix: error: --out {args.out} is a file; give a folder (default "
              f"{matrix.DEFAULT_OUT})", file=sys.stderr)
        return 2

    def previous_matrix(path: Path):
        """An existing matrix.parquet, or a one-line refusal of one esnsweep-matrix did not
        write (another tool's parquet, a truncated file)."""
        try:
            table = pd.read_parquet(path)
        except Exception as e:  # pyarrow's errors have no common base beyond Exception
            raise ConfigError(f"{path} is not a readable parquet file ({type(e).__name__}); "
                              f"remove it, or give another --out") from None
        missing = [c for c in ("study", "row", "reading", "result") if c not in table.columns]
        if missing:
            raise ConfigError(f"{path} is not a reproduction matrix (no column "
                              f"{missing[0]!r}); remove it, or give another --out")
        return table

    if args.render_only:
        previous = Path(args.out) / "matrix.parquet"
        if not previous.is_file():
            print(f"esnsweep-matrix: error: --render-only needs {previous}, which does not "
                  f"exist; run esnsweep-matrix first", file=sys.stderr)
            return 2
        try:
            table = previous_matrix(previous)
        except ConfigError as e:
            print(f"esnsweep-matrix: error: {e}", file=sys.stderr)
            return 2
        page = matrix.render(table, Path(args.out),
                             notes=matrix.notes(list(table["study"].unique())))
        print(f"esnsweep-matrix: {len(table):,} cells -> {page}")
        return 0
    chosen = args.studies or with_matrix
    for name in chosen:
        if name not in with_matrix:
            print(f"esnsweep-matrix: error: study {name!r} has no reproduction matrix; "
                  f"allowed: {', '.join(with_matrix)}", file=sys.stderr)
            return 2
    if args.resamples < 0:
        print(f"esnsweep-matrix: error: --resamples {args.resamples} must be >= 0",
              file=sys.stderr)
        return 2
    from esnsweep.runtime.store import StoreError

    previous = Path(args.out) / "matrix.parquet"
    try:  # the other studies' rows stay: one page for every study
        kept = previous_matrix(previous) if previous.is_file() else None
    except ConfigError as e:
        print(f"esnsweep-matrix: error: {e}", file=sys.stderr)
        return 2
    try:
        frames = [matrix.build(name, args.resamples, Path(args.out)) for name in chosen]
    except (ConfigError, OSError, StoreError) as e:
        print(f"esnsweep-matrix: error: {e}", file=sys.stderr)
        return 2
    table = pd.concat(frames, ignore_index=True)
    if kept is not None:
        kept = kept[~kept["study"].isin(chosen)]
        table = pd.concat([kept, table], ignore_index=True)
    matrix.write(table, Path(args.out))
    page = matrix.render(table, Path(args.out), notes=matrix.notes(list(table["study"].unique())))
    print(f"esnsweep-matrix: {len(table):,} cells -> {page}")
    return 0


console_main = console(main)
console_report = console(report_main)
console_matrix = console(matrix_main)

if __name__ == "__main__":
    console_main()
