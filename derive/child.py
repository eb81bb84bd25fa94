"""A derivation in a child process of its own: ``python -m parakin.derive.child`` (the user path).

:func:`parakin.runtime.description_cache.generated_for` starts this module with
``sys.executable -m parakin.derive.child`` so that a description whose derivation never ends
(SymPy's ``simplify`` of a large expression can run for hours, inside C code where no
Python signal handler runs) is killed, not waited for: the kernel enforces the limits set
here, and the parent kills the child at its wall-clock deadline.

Protocol (JSON lines):

* the parent writes one request on the child's stdin: ``{"text": ..., "source": ...,
  "out": ..., "budget": ..., "memory": ...}`` (the description's text, its path for
  messages, the folder that receives ``<name>/``, CPU seconds, bytes of address space),
  and keeps stdin open: its end of file (the parent died or gave up) ends the child;
* the child answers on its stdout ``{"stage": where, "hint": hint}`` at every stage of the
  derivation (so that the parent's message names the stage it was killed in), then one
  ``{"ok": true}`` or ``{"error": message}``.  Anything else printed, by the child or by
  the C libraries it calls, goes to its stderr.

Limits, set once the modules are imported (their import is not the derivation's time):
``RLIMIT_CPU`` at the CPU time used so far plus the budget plus :data:`CPU_GRACE_S` (the
in-process :class:`~parakin.derive.mechanism.Watchdog` normally stops first, with the
same message), ``RLIMIT_AS`` at the requested memory (a MemoryError then becomes a one-line
error naming the stage).
"""

from __future__ import annotations

import json
import math
import os
import resource
import sys
import threading
import time
import tomllib
from pathlib import Path

from parakin.errors import DescriptionError
from parakin.mechanisms import parse_description

from .generate import generate

CPU_GRACE_S = 1.0
"""CPU seconds past the budget before the kernel kills the child (SIGXCPU, then SIGKILL one
second later): room for the watchdog's own, more precise stop."""


def _exit_at_end_of_input(stream) -> None:
    """End the process when the parent closes the request pipe (it died or gave up)."""
    try:
        stream.read()
    finally:
        os._exit(3)


def _limit(budget: float, memory: int) -> None:
    used = time.process_time()
    soft = math.ceil(used + budget + CPU_GRACE_S)
    resource.setrlimit(resource.RLIMIT_CPU, (soft, soft + 1))
    if memory > 0:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))


def main() -> int:
    """Serve one request (see the module docstring); returns the exit status."""
    channel = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    os.dup2(2, 1)  # stray output (print, C libraries) must not corrupt the channel
    sys.stdout = sys.stderr
    request = json.loads(sys.stdin.buffer.readline())
    threading.Thread(target=_exit_at_end_of_input, args=(sys.stdin.buffer,), daemon=True).start()

    def send(**message):
        channel.write(json.dumps(message) + "\n")
        channel.flush()

    name, where = Path(request["source"]).stem or "description", "reading the description"
    try:
        send(stage=where, hint="")
        _limit(float(request["budget"]), int(request["memory"]))
        text = request["text"]
        spec = parse_description(tomllib.loads(text), request["source"], text)
        name = spec.name

        def stage(name, hint):
            nonlocal where
            where = name
            send(stage=name, hint=hint)

        generate(spec, Path(request["out"]), progress=lambda *a: None, budget=float(request["budget"]),
                 on_stage=stage)
    except DescriptionError as exc:
        send(error=str(exc))
        return 2
    except MemoryError:
        send(error=f"{name}: derivation exceeded its memory limit of {int(request['memory']) >> 20} MiB while {where}")
        return 2
    except OSError as exc:
        send(error=str(exc), errno=exc.errno, strerror=exc.strerror)
        return 2
    send(ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
