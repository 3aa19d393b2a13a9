"""The two errors a user can cause, in a module that imports nothing, so that the
command line can catch them without loading NumPy or pandas. ``gammaswarm.params``
and ``gammaswarm.result`` re-export them where they always were."""

__all__ = ["ConfigError", "OutputError"]


class ConfigError(ValueError):
    """A configuration problem, reported to the user as one line."""


class OutputError(OSError):
    """The output directory cannot be written."""


def read_text_file(path, what: str) -> str:
    """The text of ``what`` file ``path`` (a sweep, sensitivity or calibration file), a
    byte-order mark (Windows editors) dropped; ConfigError in one line if it cannot be read."""
    from pathlib import Path

    path = Path(path)
    try:
        return path.read_text(encoding="utf-8-sig")
    except OSError as e:
        raise ConfigError(f"cannot read {what} file {path}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None


def read_toml_file(path, what: str) -> tuple[dict, str]:
    """(data, text) of TOML file ``path``; ConfigError in one line if it is unreadable or
    not TOML."""
    import tomllib

    text = read_text_file(path, what)
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}") from None
