"""Typer command-line interface: thin wrappers over the library API of the same names."""
