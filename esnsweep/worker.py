"""A shard worker of ``workers=N``: ``python -m esnsweep.worker CONFIG.json i/n``.

The parent writes the validated, resolved config as JSON, so a worker computes exactly the
parent's sweep (same identity) whatever the parent's command line was.
"""

import json
import sys

import esnsweep  # noqa: F401  (process set-up before numpy/jax load)


def main(argv: list[str]) -> int:
    from esnsweep import config, store, sweep

    sweep.die_with_parent()
    raw = json.loads(open(argv[0]).read())
    raw["shard"] = argv[1]
    try:
        cfg = config.validate(raw)
        summary = sweep.run(cfg, log=lambda *_: None)
    except (config.ConfigError, store.StoreError, MemoryError) as e:
        print(f"esnsweep: error: {e}", file=sys.stderr)
        return 2
    return 130 if summary["interrupted"] else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
