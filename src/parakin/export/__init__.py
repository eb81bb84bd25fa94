"""Exports of a described mechanism for other programs: a standalone C99 library for a controller
(:mod:`~parakin.export.c_library`, ``parakin export-c``)."""
