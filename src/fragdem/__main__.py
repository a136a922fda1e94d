"""``python -m fragdem``: the command line (fragdem.cli)."""
from .cli import main

main()
