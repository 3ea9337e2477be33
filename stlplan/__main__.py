"""``python -m stlplan``: the same as the ``stlplan`` command."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
