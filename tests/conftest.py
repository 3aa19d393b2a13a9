"""Session setup shared by every test module."""

from pathlib import Path


def pytest_configure(config):
    """``--basetemp`` may name a directory several levels below one that exists
    (``--basetemp "$(mktemp -d)/a/b"``): pytest creates only its last level, so every test
    using ``tmp_path`` would error at setup. Its parents are made here."""
    base = config.option.basetemp
    if base:
        Path(base).expanduser().resolve().parent.mkdir(parents=True, exist_ok=True)
