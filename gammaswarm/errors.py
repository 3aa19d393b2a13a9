"""The two errors a user can cause, in a module that imports nothing, so that the
command line can catch them without loading NumPy or pandas. ``gammaswarm.params``
and ``gammaswarm.result`` re-export them where they always were. Beside them, what every
file of a study (sweep, sensitivity, calibration) checks alike: reading it, its integers,
and its top keys, description and method."""

__all__ = ["ConfigError", "OutputError", "as_int", "check_head", "read_text_file", "read_toml_file"]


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


def as_int(value, name: str, lo: int) -> int:
    """``value`` as an int of at least ``lo`` (a float with no fraction, as TOML gives
    ``1e6``, is one); ConfigError naming ``name`` otherwise. A bool is not an integer."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be an integer, got {value!r}")
    if value < lo:
        raise ConfigError(f"{name} must be >= {lo}, got {value}")
    return value


def check_head(data: dict, top_keys, what: str, methods) -> tuple[str, str]:
    """(description, method) of a study file's table ``data``, after refusing keys not in
    ``top_keys`` (``what`` names the file: "sensitivity", "calibration"), a description
    that is not a string, and a method missing or not in ``methods``."""
    for key in data:
        if key not in top_keys:
            raise ConfigError(f"unknown key {key!r} in the {what} file; valid keys: {', '.join(top_keys)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"description must be a string, got {description!r}")
    method = data.get("method")
    if method is None:
        raise ConfigError(f"method is missing: one of {', '.join(methods)}")
    if method not in methods:
        raise ConfigError(f"method must be one of {', '.join(methods)}; got {method!r}")
    return description, method
