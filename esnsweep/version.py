"""esnsweep's version, in a module of its own that imports nothing (the command line and
the reports read it without importing the package's API)."""

__version__ = "0.1.0"
