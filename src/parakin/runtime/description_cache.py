"""Evaluators of a description file, derived once into the cache folder.

A description that is not built in (``Mechanism("my_robot.toml")``) is
derived by ``parakin.derive`` (SymPy, the ``derive`` extra) into
``<cache>/mechanisms/<name>-<digest>/<name>/``; the digest hashes derive's
sources, the description and the tool versions, so an edit of any of them
derives again.  The folder is written under a temporary name and renamed into
place whole, so concurrent processes and killed derivations never leave a
partial folder in use.

The derivation runs in a child process (:mod:`parakin.derive.child`, started as
``sys.executable -m parakin.derive.child``, never forked from this possibly threaded
process) with hard limits: CPU time (the budget, ``RLIMIT_CPU``), address space
(:data:`DERIVE_MEMORY`, ``RLIMIT_AS``) and a wall-clock deadline here
(:func:`_wall_limit`), past which the child is killed.  The child reports each stage it
enters, so a derivation stopped at a limit is one line naming the stage and what to give
instead; its folder is removed.  An exception here (Ctrl-C, SIGTERM) kills the child too.
Before starting it, one line on stderr says that the description is being derived and how
long that takes (:data:`ANNOUNCE`, off for ``--quiet``).
"""

from __future__ import annotations

import json
import os
import selectors
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from parakin.errors import DescriptionError, GeneratedArtifactError
from parakin.mechanisms import consistency
from parakin.mechanisms.spec import MechanismSpec
from parakin.progress import note
from parakin.runtime import cache as _cache

__all__ = ["ANNOUNCE", "DERIVE_MEMORY", "derive_in_child", "generated_for"]

ANNOUNCE = True
"""The note on stderr before a derivation (``parakin --quiet`` turns it off)."""

DERIVE_MEMORY = 6 << 30
"""Bytes of address space (``RLIMIT_AS``) of a derivation's child process: the built-ins'
derivations peak well below 1 GiB of resident memory (SymPy, CasADi and NumPy's mappings
take about 1.5 GiB of address space), 6 GiB leaves room and still keeps a runaway
derivation off the rest of the machine."""

STARTUP_S = 30.0
"""Wall seconds allowed for the child to start (import SymPy and CasADi) on a loaded machine,
and again on top of the budget for writing its files."""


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
        cannot be written; one line saying what to do.
    DescriptionError
        The description cannot be derived, or its derivation exceeded a limit
        (:func:`derive_in_child`)."""
    try:
        from parakin.derive.generate import inputs_digest  # derive's library module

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
        consistency.check_before_deriving(spec)  # what can be checked without SymPy, in a second
        tmp = _cache.build_folder(folder)
        try:
            if ANNOUNCE:
                note(f"parakin: deriving {spec.source or spec.name} (first use; about 20-60 s, "
                     f"cached afterwards in {folder})")
            derive_in_child(spec, tmp, folder=folder)
            try:
                os.replace(tmp, base)  # atomic; fails if another process won the race
            except OSError as exc:
                if not (target / "MANIFEST.json").exists():
                    raise _cache.cache_error(folder, exc, "write to") from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)  # gone already when the rename succeeded
    return str(target)


def _wall_limit(budget: float) -> float:
    """Wall-clock seconds a derivation of CPU budget ``budget`` may take, once the child has
    started, before it is killed: twice the budget (a machine loaded by other jobs) plus
    :data:`STARTUP_S` (writing and checking the files)."""
    return 2.0 * budget + STARTUP_S


def derive_in_child(spec: MechanismSpec, out, budget: float | None = None, memory: int = DERIVE_MEMORY,
                    wall: float | None = None, folder=None) -> None:
    """Derive ``spec`` into ``out/<name>/`` in a child process with hard limits.

    Parameters
    ----------
    spec : MechanismSpec
        The description (its ``text`` is sent to the child, which parses it again).
    out : path
        The folder that receives ``<name>/`` (the caller removes it on an error).
    budget : float, optional
        CPU seconds (default :data:`parakin.derive.mechanism.DERIVE_BUDGET_S`, 60 s).
    memory : int
        Bytes of address space of the child (:data:`DERIVE_MEMORY`).
    wall : float, optional
        Wall-clock seconds from the child's start (its imports done) before it is killed
        (default :func:`_wall_limit`).
    folder : path, optional
        The cache folder, for the message of a failed write (default ``out``).

    Returns
    -------
    None
        ``out/<name>/`` is written.

    Raises
    ------
    DescriptionError
        The description cannot be derived, or the derivation exceeded its CPU budget,
        its memory or its wall-clock time: one line naming the stage it was in and what
        to give instead.
    GeneratedArtifactError
        The child could not write ``out``, or it failed in another way (the end of its
        stderr is quoted).
    """
    if budget is None:
        # the derive extra (SymPy): present by now, inputs_digest imported it
        from parakin.derive.generate import DERIVE_BUDGET_S

        budget = DERIVE_BUDGET_S
    wall = _wall_limit(budget) if wall is None else wall
    folder = out if folder is None else folder
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    request = {"text": spec.text, "source": spec.source, "out": str(out), "budget": float(budget),
               "memory": int(memory)}
    with tempfile.TemporaryFile() as errors:
        # -m puts the working folder first on sys.path: run in our own empty folder, so that a
        # casadi.py or numpy.py where the user stands is never imported
        child = subprocess.Popen([sys.executable, "-m", "parakin.derive.child"], stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, stderr=errors, cwd=out)
        try:
            child.stdin.write((json.dumps(request) + "\n").encode())
            child.stdin.flush()
            answer, where, hint = _follow(child, wall)
        finally:  # also on Ctrl-C and SIGTERM (an exception here): the child never outlives the call
            if child.poll() is None:
                child.kill()
            child.wait()
            for pipe in (child.stdin, child.stdout):
                try:
                    pipe.close()
                except OSError:  # the child is gone: a broken pipe on close
                    pass
        errors.seek(0, os.SEEK_END)
        errors.seek(max(0, errors.tell() - 2000))
        tail = errors.read().decode("utf-8", "replace").strip().splitlines()[-3:]
    _raise_for(spec, answer, where, hint, child.returncode, budget, wall, memory, tail, folder)


def _follow(child, wall: float):
    """Read the child's answers until its last one, its end or the deadline (then kill it):
    :data:`STARTUP_S` for its first answer (its imports), then ``wall`` seconds.
    Returns (last answer or None, stage, hint); a timed-out child has answer ``{"wall": True}``."""
    where, hint, buffer = "starting", "", b""
    deadline, started = time.monotonic() + STARTUP_S, False
    with selectors.DefaultSelector() as sel:
        sel.register(child.stdout, selectors.EVENT_READ)
        while True:
            if not started and where != "starting":
                deadline, started = time.monotonic() + wall, True
            left = deadline - time.monotonic()
            if left <= 0 or not sel.select(timeout=left):
                child.kill()
                return {"wall": True}, where, hint
            chunk = os.read(child.stdout.fileno(), 65536)
            if not chunk:
                return None, where, hint
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                message = json.loads(line)
                if "stage" in message:
                    where, hint = message["stage"], message["hint"]
                elif "ok" in message or "error" in message:
                    return message, where, hint


def _raise_for(spec, answer, where, hint, status, budget, wall, memory, tail, folder) -> None:
    """Nothing if the child succeeded, else the one-line error of how it ended."""
    if answer is not None and answer.get("ok"):
        return
    if answer is not None and "error" in answer:
        if "errno" in answer:  # the child could not write its folder
            exc = OSError(answer["errno"], answer["strerror"] or answer["error"])
            raise _cache.cache_error(folder, exc, "write to")
        raise DescriptionError(answer["error"])
    then = f" while {where}" + (f"; {hint}" if hint else "")
    if answer is not None and answer.get("wall"):
        raise DescriptionError(f"{spec.name}: derivation exceeded its time limit of {wall:g} s (wall clock){then}")
    if status in (-signal.SIGXCPU, -signal.SIGKILL):  # RLIMIT_CPU (its soft, then its hard limit)
        raise DescriptionError(f"{spec.name}: derivation exceeded its budget of {budget:g} s CPU time{then}")
    raise GeneratedArtifactError(f"{spec.name}: the derivation's process ended with status {status}{then}"
                                 + (f" ({' / '.join(tail)})" if tail else ""))
