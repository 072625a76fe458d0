"""Subcommands of the ``cosim`` console script (one module each)."""
