"""`python -m explorenav.cli`."""

from explorenav.cli import main

main()
