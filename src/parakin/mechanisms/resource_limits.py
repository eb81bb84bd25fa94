"""Resource limits for description files (the one place they are stated).

A description file is untrusted input (users share them like URDFs): reading,
parsing and deriving it must never run code, hang or exhaust memory.  These
bounds are far above what a real mechanism needs (the built-in ones use at
most 4 limbs, 3 joints per limb, 12 ``let`` names, expressions of 60
characters, nesting depth 8, exponent 2) and low enough that parsing a
hostile file stays in milliseconds and deriving it in SymPy stays bounded.
Exceeding one raises :class:`~parakin.mechanisms.spec.DescriptionError`
naming the key and the limit.
"""

from __future__ import annotations

MAX_FILE_BYTES = 256 * 1024  # a description file (the built-ins are ~4 KiB)
MAX_TEXT_CHARS = 20_000  # one free-text field (title, description, doc, ...)
MAX_LIMB_NAME_CHARS = 100  # a limb name after filling its template
MAX_LIMBS = 12  # limbs after expanding `foreach`
MAX_FOREACH = 12  # values per `foreach` list
MAX_JOINTS = 6  # joints per limb (connectivity is at most 6 anyway)
MAX_LETS = 64  # `let` names per limb
MAX_BODIES = 6  # `[[limbs.bodies]]` per limb (one per link between joints is the most a chain has)
MAX_PARAMETERS = 32  # geometry parameters
MAX_CONDITIONS = 16  # geometric conditions on the parameters ([[conditions]])
MAX_COORDINATES = 6  # generalized (and, separately, constrained) coordinates
MAX_EXPR_CHARS = 1000  # one expression string
MAX_EXPR_DEPTH = 32  # nesting depth of an expression's syntax tree
MAX_EXPONENT = 16  # |exponent| of a power; exponents must be constant numbers
MAX_LITERAL = 1e15  # |number| of a literal or of constant integer arithmetic

__all__ = [name for name in dir() if name.startswith("MAX_")]
