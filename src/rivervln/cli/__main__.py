"""``python -m rivervln.cli``: the same as the ``rivervln`` command."""

from rivervln.cli import main

main()
