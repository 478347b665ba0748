"""esnsweep: JAX-batched hyperparameter sweeps of echo state networks.

Public API: ``load_results(path)`` -> pandas DataFrame of a results folder,
``rebuild(row)`` -> the exact network of a result row as NumPy arrays.
The command lines are ``esnsweep`` (run a sweep) and ``esnsweep-report`` (render a report).
"""

from esnsweep.store import load_results as load_results

__version__ = "0.1.0"


def rebuild(row):
    """The network of one result row; see :func:`esnsweep.rebuilding.rebuild`."""
    from esnsweep.rebuilding import rebuild as _rebuild

    return _rebuild(row)
