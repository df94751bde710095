"""``python -m rivervln``: the same entry point as the ``rivervln`` console script (``rivervln.cli:main``)."""

from rivervln.cli import main

if __name__ == "__main__":
    main()
