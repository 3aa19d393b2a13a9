"""Names a package imports on first use (PEP 562), so that importing it, and the command
line's ``--help``, load none of NumPy, pandas, matplotlib or SALib."""

from importlib import import_module

__all__ = ["lazy_names"]


def lazy_names(package: str, namespace: dict, defined_in: dict):
    """``(__getattr__, __dir__)`` for ``package``, whose ``namespace`` (its globals) gets
    each name of ``defined_in`` (name -> submodule) from that submodule on first use."""

    def __getattr__(name):
        module = defined_in.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(f"{package}.{module}"), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(namespace.get("__all__", ())) | set(defined_in))

    return __getattr__, __dir__
