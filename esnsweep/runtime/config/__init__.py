"""The configuration, from files to a checked :class:`SweepConfig`, in four steps:

- :mod:`~esnsweep.runtime.config.locations`: where the files are (``configs/``, the
  ``sweep`` group of ``sweeps/``);
- :mod:`~esnsweep.runtime.config.compose`: Hydra's compose API on them with the run's
  overrides (the command line is the Hydra application of :mod:`esnsweep.app.hydra_app`);
- :mod:`~esnsweep.runtime.config.errors`: Hydra's own errors (unknown key, wrong type,
  unknown config group option) as one line each;
- :mod:`~esnsweep.runtime.config.naming`: the default results and report folders;
- :mod:`~esnsweep.runtime.config.validation`: every value checked, a :class:`ConfigError`
  with one line naming the key, the bad value and what is allowed.

The keys and their types are the schema of :mod:`esnsweep.runtime.schema`. The command line
turns a ConfigError into its line and exit status 2. The names below are the package's
interface: ``config.compose(overrides)``, ``config.validate(cfg)``, ...
"""

from esnsweep.runtime.checks import ConfigError
from esnsweep.runtime.config.compose import (AXIS_KEYS, axis_overrides, compose, hydra_value,
                                             no_chdir, plain, plain_config, plain_node,
                                             user_config_dirs, version_base)
from esnsweep.runtime.config.errors import LAUNCHER_EXTRAS, first_line, hydra_error_line
from esnsweep.runtime.config.locations import (CONFIG_DIR, PACKAGE_ROOT, REPO_ROOT, SWEEP_DIR,
                                               available_sweeps, available_tasks)
from esnsweep.runtime.config.naming import (FOLDER_NAME_MAX, IDENTITY_KEYS, SEARCH_PLACE_KEYS,
                                            default_folder, results_dir_of, sweep_base,
                                            variant)
from esnsweep.runtime.config.validation import (DTYPES, PAIRINGS, READOUTS, SweepConfig,
                                                check_grid, check_search, validate)

__all__ = [
    "AXIS_KEYS", "CONFIG_DIR", "DTYPES", "FOLDER_NAME_MAX", "IDENTITY_KEYS", "LAUNCHER_EXTRAS",
    "PACKAGE_ROOT", "PAIRINGS", "READOUTS", "REPO_ROOT", "SEARCH_PLACE_KEYS", "SWEEP_DIR",
    "ConfigError", "SweepConfig", "available_sweeps", "available_tasks", "axis_overrides",
    "check_grid", "check_search", "compose", "default_folder", "first_line",
    "hydra_error_line", "hydra_value", "no_chdir", "plain", "plain_config", "plain_node",
    "results_dir_of", "sweep_base", "user_config_dirs", "validate", "variant", "version_base",
]
