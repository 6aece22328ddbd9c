"""``python -m ugvbench.cli``: the command line."""

from ugvbench.cli import main

main()
