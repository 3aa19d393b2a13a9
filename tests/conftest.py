"""Session setup shared by every test module."""

from pathlib import Path


def pytest_configure(config):
    """``--basetemp`` may name a directory several levels below one that exists
    (``--basetemp "$(mktemp -d)/a/b"``): pytest creates only its last level, so every test
    using ``tmp_path`` would error at setup. Its parents are made here."""
    base = config.option.basetemp
    if base:
        Path(base).expanduser().resolve().parent.mkdir(parents=True, exist_ok=True)


#: most workers ``-n auto`` starts (pyproject.toml): each worker is a process that
#: compiles or loads the run loops (~0.5 GB), and the suite's long tests are ~50
#: agreement scenarios, which 4 workers already share out evenly
MAX_WORKERS = 4


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker per core this process may use, at most MAX_WORKERS."""
    from gammaswarm.system import usable_cores

    return min(MAX_WORKERS, usable_cores())
