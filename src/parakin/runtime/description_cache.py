"""Evaluators of a description file, derived once into the cache folder.

A description that is not built in (``Mechanism("my_robot.toml")``) is
derived by ``parakin.derive`` (SymPy, the ``derive`` extra) into
``<cache>/mechanisms/<name>-<digest>/<name>/``; the digest hashes derive's
sources, the description and the tool versions, so an edit of any of them
derives again.  The folder is written under a temporary name and renamed into
place whole, so concurrent processes and killed derivations never leave a
partial folder in use.
"""

from __future__ import annotations

import os
import shutil

from parakin.errors import GeneratedArtifactError
from parakin.mechanisms.spec import MechanismSpec
from parakin.runtime import cache as _cache

__all__ = ["generated_for"]


def generated_for(spec: MechanismSpec) -> str:
    """The folder of a description file's generated evaluators, derived if not in the cache.

    Parameters
    ----------
    spec : MechanismSpec
        The parsed description (its ``text`` is hashed into the folder name).

    Returns
    -------
    str
        Path of ``<cache>/mechanisms/<name>-<digest>/<name>``.

    Raises
    ------
    GeneratedArtifactError
        SymPy (the ``derive`` extra) is not installed, or the cache folder
        cannot be written; one line saying what to do."""
    try:
        from parakin.derive.generate import generate, inputs_digest  # derive's library module

        digest = inputs_digest(spec.text)  # imports SymPy (its version is part of the digest)
    except ImportError as exc:
        missing = getattr(exc, "name", None) or str(exc)
        raise GeneratedArtifactError(
            f"{spec.source} is a description file: deriving its evaluators needs SymPy, which is not installed "
            f"({missing}); pip install 'parakin[derive]'"
        ) from None
    folder = _cache.cache_dir() / "mechanisms"
    base = folder / f"{spec.name}-{digest[:16]}"
    target = base / spec.name
    if not (target / "MANIFEST.json").exists():
        _cache.ensure_folder(folder)
        _cache.remove_stale_builds(folder)  # left by a derivation that was killed
        tmp = _cache.build_folder(folder)
        try:
            try:
                generate(spec, tmp, progress=lambda *a: None)
            except OSError as exc:
                raise _cache.cache_error(folder, exc, "write to") from None
            try:
                os.replace(tmp, base)  # atomic; fails if another process won the race
            except OSError as exc:
                if not (target / "MANIFEST.json").exists():
                    raise _cache.cache_error(folder, exc, "write to") from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)  # gone already when the rename succeeded
    return str(target)
