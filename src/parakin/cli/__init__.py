"""The ``parakin`` command line (``parakin simulate``, ``retime``, ``workspace``, ``export-c``, ...)."""

from parakin.cli.app import main

__all__ = ["main"]
