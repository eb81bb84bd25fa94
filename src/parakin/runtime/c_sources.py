"""The C source of each compiled library, cut from the verified generated files.

One evaluator's library is the kernels' prelude, its kernel (and the joint-limit kernel
whose bit its status decides), its per-sample status (:mod:`parakin.runtime.c_status`)
and its chunked status (:mod:`parakin.runtime.c_blocked_status`).  Two libraries are
larger: :data:`FORWARD` (Newton's forward kinematics calls several kernels: the whole
kernels file, ``<name>_forward.c`` and the packed entry points of :func:`packed_source`)
and :data:`CONDITION` (the condition number calls the Jacobian kernel).
"""

from __future__ import annotations

import ctypes
import hashlib

from parakin.errors import GeneratedArtifactError
from parakin.runtime import c_blocked_status as _blocked_status
from parakin.runtime import c_status as _status
from parakin.runtime.artifacts import manifest, signature, stem, verified_bytes
from parakin.runtime.c_simulation import SIMULATION, simulation_source
from parakin.runtime.memo import loaded
from parakin.runtime.tolerances import output_threshold_c, squared_threshold_c

__all__ = ["CONDITION", "FORWARD", "MotionPacked", "Packed", "cut_kernel", "has_limit_bit", "kernel_source",
           "packed_source", "without_provenance"]

FORWARD = "forward"  # the library of <name>_forward.c (with all kernels) in c_library

CONDITION = "condition"  # the library of <name>_condition.c (with the jacobian kernel)


def without_provenance(data: bytes) -> bytes:
    """A generated C file without its leading provenance comment (what generated it, from which
    inputs digest, how to regenerate).

    That comment changes with every regeneration (the digest hashes derive's sources, so an edit
    of a docstring in errors.py changes it) while the code does not; compiling and keying the
    cache on the code alone keeps every compiled kernel valid across such regenerations (before,
    each one cost about 15 CPU minutes of ``cc -O3``).  A comment never changes the object code."""
    if data.startswith(b"/*"):
        end = data.find(b"*/\n")
        if end >= 0:
            return data[end + 3:]
    return data


def kernel_source(mechanism: str, name: str) -> tuple[bytes, str]:
    """The C source of one evaluator (the kernels' prelude, its kernel and its status function)
    and the sha256 of the generated kernels file it is cut from (both without the files'
    provenance comments, :func:`without_provenance`).

    Cut from the verified ``<name>_kernels.c`` (compiling one evaluator instead of all
    of them takes seconds instead of a minute); derive/ writes each kernel as its
    comment block, ``void <prefix><name>(...)`` and a body closed by ``}`` alone on a line."""
    data = without_provenance(verified_bytes(mechanism, f"{stem(mechanism)}_kernels.c"))
    if name == FORWARD:  # Newton forward kinematics calls several kernels: the whole file, then it
        forward = f"{stem(mechanism)}_forward.c"
        if f"{stem(mechanism)}/{forward}" not in manifest(mechanism)["files"]:
            raise GeneratedArtifactError(f"no generated {forward} for {mechanism!r}; run `make regenerate`")
        return (data + b"\n" + without_provenance(verified_bytes(mechanism, forward))
                + packed_source(f"parakin_{stem(mechanism)}_").encode(), hashlib.sha256(data).hexdigest())
    if name == SIMULATION:  # the simulation core: its own code only (the kernels come as pointers)
        return simulation_source(mechanism).encode(), hashlib.sha256(data).hexdigest()
    if name == CONDITION:  # the condition-number kernel calls the jacobian kernel: that one, then it
        cond = f"{stem(mechanism)}_condition.c"
        if f"{stem(mechanism)}/{cond}" not in manifest(mechanism)["files"]:
            raise GeneratedArtifactError(f"no generated {cond} for {mechanism!r}; run `make regenerate`")
        source, file_sha = kernel_source(mechanism, "jacobian")
        return source + b"\n" + without_provenance(verified_bytes(mechanism, cond)), file_sha
    text = data.decode("utf-8")
    prefix = f"parakin_{stem(mechanism)}_"
    sig = signature(name, mechanism)  # GeneratedArtifactError for an unknown evaluator
    # the joint-limit kernel whose bit 64 the status decides in the same call (parakin.runtime.c_status)
    limit = _status.limit_evaluator(name, manifest(mechanism)["signatures"])
    try:
        first = text.index(f"\nvoid {prefix}")
        prelude = text[:text.rindex("\n/* ", 0, first) + 1]
    except ValueError:
        raise GeneratedArtifactError(f"generated file {stem(mechanism)}_kernels.c has no kernel; "
                                     "run `make regenerate`") from None
    kernels = [cut_kernel(mechanism, text, prefix, k) for k in ([name] + ([limit[0]] if limit else []))]
    source = (prelude + "\n".join(kernels) + "\n" + _status.status_source(prefix, name, sig, limit) + "\n"
              + _blocked_status.chunk_source(prefix, name, sig, limit))
    return source.encode("utf-8"), hashlib.sha256(data).hexdigest()


def cut_kernel(mechanism: str, text: str, prefix: str, name: str) -> str:
    """Kernel ``name`` with its comment block, cut from the generated kernels file's ``text``."""
    try:
        start = text.index(f"\nvoid {prefix}{name}(")
        begin = text.rindex("\n/* ", 0, start) + 1
        end = text.index("\n}\n", start) + 3
    except ValueError:
        raise GeneratedArtifactError(f"generated file {stem(mechanism)}_kernels.c has no kernel {name!r}; "
                                     "run `make regenerate`") from None
    return text[begin:end]


_D = ctypes.c_void_p


def packed_source(prefix: str) -> str:
    """C source appended to the forward library by the runtime: ``<prefix>forward_kinematics_limited``
    (and ``forward_motion_screened``) with its arguments packed in one struct (one ctypes argument for a bound evaluator,
    :class:`parakin.bound.BoundForwardKinematics`; every member 8 bytes, no padding)."""
    return (f"\n/* the batch forward kinematics with its arguments in one struct (parakin/runtime/c_sources.py) */\n"
            f"struct {prefix}fk_packed {{ long n; const double *q, *g0, *geometry; double tol; long max_iterations;"
            " double *out_g, *out_residual; int *out_status; const double *limits; };\n"
            f"long {prefix}forward_kinematics_packed(const struct {prefix}fk_packed *a)\n{{\n"
            f"    return {prefix}forward_kinematics_limited(a->n, a->q, a->g0, a->geometry, a->limits, a->tol, "
            "a->max_iterations, a->out_g, a->out_residual, a->out_status);\n}\n"
            "\n/* forward_motion_screened with its arguments in one struct (parakin/runtime/c_sources.py,\n"
            "   parakin.bound.BoundForwardMotion); params[2], params[3] (the squared thresholds) are\n"
            "   computed here from the call's own rates and accelerations, as screen_parameters does */\n"
            f"struct {prefix}fm_packed {{ long n; const double *q, *q_a_dot, *q_a_ddot, *g0, *geometry, *limits; "
            "double *params; double tol; long max_iterations; double *out_g, *out_twist, *out_accel, *out_acc, "
            "*out_residual; int *out_status; long f; };\n"
            f"long {prefix}forward_motion_packed(const struct {prefix}fm_packed *a)\n{{\n"
            "    double v = 0.0, acc = 0.0;\n"
            "    for (long j = 0; j < a->n * a->f; ++j) {\n"
            "        const double x = fabs(a->q_a_dot[j]), y = fabs(a->q_a_ddot[j]);\n"
            "        v = x > v ? x : v;\n"
            "        acc = y > acc ? y : acc;\n"
            "    }\n"
            "    const double L = a->params[6], scale = L > 1.0 ? L : 1.0;\n"
            "    v *= scale; acc *= scale;\n"
            "    for (int k = 2; k < 4; ++k) {\n"
            f"        const double thr = {output_threshold_c('v', '(k == 3 ? acc : 0.0)', 'L')};\n"
            f"        a->params[k] = {squared_threshold_c('thr')};\n"
            "    }\n"
            f"    return {prefix}forward_motion_screened(a->n, a->q, a->q_a_dot, a->q_a_ddot, a->g0, a->geometry, "
            "a->limits, a->params, a->tol, a->max_iterations, a->out_g, a->out_twist, a->out_accel, a->out_acc, "
            "a->out_residual, a->out_status);\n}\n")


class Packed(ctypes.Structure):
    """The struct of :func:`packed_source`."""

    _fields_ = [("n", ctypes.c_long), ("q", _D), ("g0", _D), ("geometry", _D), ("tol", ctypes.c_double),
                ("max_iterations", ctypes.c_long), ("out_g", _D), ("out_residual", _D), ("out_status", _D),
                ("limits", _D)]


class MotionPacked(ctypes.Structure):
    """The struct of ``forward_motion_packed`` (:func:`packed_source`)."""

    _fields_ = [("n", ctypes.c_long), ("q", _D), ("q_a_dot", _D), ("q_a_ddot", _D), ("g0", _D), ("geometry", _D),
                ("limits", _D), ("params", _D), ("tol", ctypes.c_double), ("max_iterations", ctypes.c_long),
                ("out_g", _D), ("out_twist", _D), ("out_accel", _D), ("out_acc", _D), ("out_residual", _D),
                ("out_status", _D), ("f", ctypes.c_long)]


@loaded
def has_limit_bit(mechanism: str, name: str) -> bool:
    """Whether evaluator ``name``'s C status can decide the joint-limit bit itself (it takes the
    pose and the mechanism has a limit kernel: :func:`parakin.runtime.c_status.limit_evaluator`)."""
    return _status.limit_evaluator(name, manifest(mechanism)["signatures"]) is not None
