"""``python -m hqpbench.cli``."""

from . import main

main()
