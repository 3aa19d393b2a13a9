"""The two errors a user can cause, in a module that imports nothing, so that the
command line can catch them without loading NumPy or pandas. ``gammaswarm.params``
and ``gammaswarm.result`` re-export them where they always were."""

__all__ = ["ConfigError", "OutputError"]


class ConfigError(ValueError):
    """A configuration problem, reported to the user as one line."""


class OutputError(OSError):
    """The output directory cannot be written."""
