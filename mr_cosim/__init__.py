"""Command line, data files and glue for the mr-cosim toolkit."""

__version__ = "0.1.0"
