"""Command lines: ``esnsweep [OVERRIDES...]`` and ``esnsweep-report RESULTS [--out DIR]``.

A user mistake (bad config value, unknown key or sweep, unusable folder) ends with one line
on stderr, ``esnsweep: error: ...``, exit status 2, no traceback and nothing written.
"""

from __future__ import annotations

import argparse
import sys

USAGE = """usage: esnsweep [--cfg] [KEY=VALUE ...]

Run a sweep of echo state networks configured by Hydra overrides, e.g.
  esnsweep                                   # the demo sweep
  esnsweep sweep=motor_primitives/set1       # 11,340 networks
  esnsweep sweep=motor_primitives/set2 grid.n_units='[10,15]' grid.replicates=5 task.scheme=joint_abs
  esnsweep sweep=motor_primitives/set3 dry_run=true
Options:
  --cfg      print the resolved configuration and exit
  -h/--help  this text
Keys: see configs/config.yaml; sweeps: see sweeps/.
"""


def _fail(msg: str, code: int = 2) -> int:
    print(f"esnsweep: error: {msg}", file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        print(USAGE)
        return 0
    print_cfg = "--cfg" in argv
    overrides = [a for a in argv if a != "--cfg"]
    bad = [a for a in overrides if a.startswith("-") or "=" not in a]
    if bad:
        return _fail(f"argument {bad[0]!r} is not KEY=VALUE; see esnsweep --help")

    from esnsweep import config

    try:
        composed = config.compose(overrides)
        cfg = config.validate(composed)
    except config.ConfigError as e:
        return _fail(str(e))
    if print_cfg:
        from omegaconf import OmegaConf

        print(OmegaConf.to_yaml(composed), end="")
        return 0

    from esnsweep import sweep

    if cfg.dry_run:
        print(sweep.dry_run_text(cfg))
        return 0

    from esnsweep import store

    if cfg.task["name"] == "navigation" and cfg.task["evaluation"] == "online":
        return _online(cfg)
    try:
        summary = sweep.run(cfg, argv=argv)
    except (store.StoreError, MemoryError) as e:
        return _fail(str(e))
    except KeyboardInterrupt:
        print(f"esnsweep: aborted; completed parts in {cfg.output_dir} are intact. Resume with "
              f"the same command: esnsweep {' '.join(argv)}", file=sys.stderr)
        return 130
    if summary["interrupted"]:
        print(
            f"esnsweep: interrupted after {summary['computed']:,} networks; completed parts are "
            f"in {summary['folder']}. Resume with the same command: esnsweep {' '.join(argv)}",
            file=sys.stderr,
        )
        return 130
    print(
        f"esnsweep: {summary['computed']:,} networks in {summary['wall_time_s']:.1f} s "
        f"({summary['networks_per_s']:,.0f} net/s) -> {summary['folder']}"
    )
    if cfg.report:
        from esnsweep.report import render

        try:
            out = render.render_report(cfg.output_dir, cfg.report_dir)
        except (FileNotFoundError, OSError) as e:
            return _fail(f"report: {e}")
        print(f"esnsweep: report -> {out}")
    return 0


def _online(cfg) -> int:
    """``sweep=navigation/online``: the closed-loop study (not a grid of networks)."""
    from esnsweep import online

    t = cfg.task
    if cfg.output_dir.exists() and any(cfg.output_dir.iterdir()) and not cfg.overwrite:
        return _fail(f"output_dir={str(cfg.output_dir)!r} is not empty; use another output_dir "
                     f"or overwrite=true")
    results = online.run_study(cfg.output_dir, t["controllers"], t["tries"], t["repeats"])
    print((cfg.output_dir / "online.md").read_text(), end="")
    print(f"esnsweep: {len(results):,} tries -> {cfg.output_dir / 'online.parquet'}")
    if cfg.report:
        print(f"esnsweep: report -> {online.render(cfg.report_dir, results, cfg.sweep_name)}")
    return 0


def report_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="esnsweep-report", description="Render the HTML + PNG report of a results folder."
    )
    parser.add_argument("results", nargs="+",
                        help="results folder(s) (or part files); several render one report")
    parser.add_argument("--out", default=None, help="report folder (default reports/<sweep>)")
    parser.add_argument("--generalisation-sample", type=int, default=100,
                        help="below-median networks per scheme for the posture test (0 skips)")
    args = parser.parse_args(argv)
    from esnsweep.report import render

    try:
        results = args.results[0] if len(args.results) == 1 else args.results
        out = render.render_report(results, args.out, args.generalisation_sample)
    except (FileNotFoundError, ValueError) as e:
        print(f"esnsweep-report: error: {e}", file=sys.stderr)
        return 2
    print(f"esnsweep-report: report -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
