"""`python -m gwtool` runs the CLI."""

from gwtool.cli.main import main

main()
