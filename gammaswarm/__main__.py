"""``python -m gammaswarm``: the same as the ``gammaswarm`` command."""

from .cli import main

if __name__ == "__main__":
    main()
