"""What the commands share: their errors, option types and options, the run's length unit,
per-actuator values, the mechanism and geometry from the options, trajectory.csv, and the
writing of an output folder (figures, summary files, the staged atomic write that removes
an earlier run's stale outputs)."""

from __future__ import annotations

import argparse
import contextlib
import errno
import hashlib
import json
import math
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from parakin import budget
from parakin import files as _files
from parakin.analysis.trajectory import TrajectoryFileError, read_trajectory_csv, with_unit
from parakin.errors import FileAccessError
from parakin.mechanism import get
from parakin.mechanisms import BUILTIN, DescriptionError
from parakin.progress import Stages
from parakin.runtime import evaluators as _evaluators


class UsageError(Exception):
    """Bad options or input: exit status 2 with a one-line message."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM: exit status 128 + signal number, one line.

    A BaseException like KeyboardInterrupt, so that no ``except Exception``
    on the way swallows it.  ``written`` is the output folder when the signal
    arrived while the results were being renamed into place (deferred until
    they all were)."""

    def __init__(self, signum: int, written: Path | None = None):
        super().__init__(signum)
        self.signum = signum
        self.written = written


# --- option types and options ------------------------------------------------------
def finite(kind):
    """Option type: a finite number (``kind`` 'positive': and > 0)."""
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r} is not finite")
        if kind == "positive" and v <= 0:
            raise argparse.ArgumentTypeError(f"{text!r} must be positive")
        return v

    return conv


def folder_option_type(text):
    """Option type of an output folder (``--out DIR``, ``export-c DIR``): a path, never empty
    (``""`` would name the current folder and overwrite its files)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("the output folder is empty; give a folder name (. for the current one)")
    return Path(text)


def param(text):
    """Option type of ``--param NAME=VALUE``: (name, positive value)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE")
    return name.strip(), finite("positive")(value)


def values(kind):
    """Option type: a comma-separated list of finite numbers (``kind`` names the option)."""
    def conv(text):
        try:
            vals = [float(v) for v in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
        if not all(math.isfinite(v) for v in vals):
            raise argparse.ArgumentTypeError(f"{text!r} has non-finite values")
        return vals

    return conv


def quiet_option(p):
    p.add_argument("--quiet", action="store_true",
                   help="nothing on stderr but errors: no progress bar (shown on a terminal for runs over about "
                        "a second; PARAKIN_PROGRESS=1 shows it always, 0 never) and no compilation notes")


def _memory_size(text):
    """Option type of ``--max-memory``: bytes from a size such as 8G, 500M or 2.5GiB."""
    try:
        return budget.parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--max-memory: ")) from None


def max_memory_option(p):
    """``--max-memory SIZE``: the memory budget of the run (:mod:`parakin.budget`; ``parakin.cli.app``
    sets it around the command)."""
    p.add_argument("--max-memory", type=_memory_size, metavar="SIZE",
                   help="memory a request may need, e.g. 8G, 500M (default: PARAKIN_MAX_MEMORY, else "
                        f"{budget.format_size(budget.DEFAULT_MAX_MEMORY)}); a larger one is refused before it starts")


def backend_option(p, what="evaluator backend"):
    """``--backend``, default ``auto`` (:func:`parakin.runtime.evaluators.resolve_backend`); :func:`setup` resolves it."""
    p.add_argument("--backend", choices=list(_evaluators.BACKEND_CHOICES), default=_evaluators.DEFAULT_BACKEND,
                   help=f"{what}: auto (default: compiled C when a C compiler works, else NumPy; "
                        f"${_evaluators.BACKEND_ENV} overrides it), numpy, casadi (CasADi VM) or c (compiled C)")


def mechanism_option(p):
    p.add_argument("--mechanism", default="prs3", metavar="NAME|FILE",
                   help=f"built-in ({', '.join(BUILTIN)}; default prs3, the Sprint Z3) or a description .toml")


def length_unit_option(p, help=None):
    p.add_argument("--length-unit", choices=["m", "mm"], default="m", help=help)


def param_option(p, help="a geometry parameter of the mechanism (repeatable)"):
    p.add_argument("--param", type=param, action="append", default=[], metavar="NAME=VALUE", help=help)


# --- the mechanism, its geometry, its units ---------------------------------------------
def setup(args):
    """The run's mechanism (--mechanism), length unit (--length-unit) and geometry (--param); a
    ``--backend auto`` becomes the backend it means (the summary names the one that ran)."""
    if getattr(args, "backend", None) is not None:
        try:
            args.backend = _evaluators.resolve_backend(args.backend, "--backend", announce=not getattr(args, "quiet", False))
        except ValueError as exc:  # $PARAKIN_BACKEND
            raise UsageError(str(exc)) from None
    length = LengthUnit(args.length_unit)
    mech = mechanism(args)
    return mech, length, geometry(mech, args, length)


def mechanism(args):
    """The mechanism of ``--mechanism``."""
    try:
        return get(args.mechanism)
    except DescriptionError as exc:
        raise UsageError(str(exc)) from None


class LengthUnit:
    """The run's ``--length-unit`` ('m' or 'mm'): lengths in options, input files and output
    are in it, everything computed in SI.  ``scale`` is a length unit in m, ``k`` a metre in
    length units."""

    def __init__(self, name: str):
        self.name = name
        self.scale = 1e-3 if name == "mm" else 1.0
        self.k = 1.0 / self.scale

    def to_si(self, units: Iterable[str]) -> np.ndarray:
        """Per value whose SI unit is ``units[i]``: the factor from the run's unit to SI
        (``scale`` for a length 'm', 1 for anything else)."""
        return np.array([self.scale if u == "m" else 1.0 for u in units])

    def from_si(self, units: Iterable[str]) -> np.ndarray:
        """The factors from SI to the run's unit (``k`` for a length, else 1)."""
        return np.array([self.k if u == "m" else 1.0 for u in units])


def coordinate_units(mech) -> list[str]:
    """SI units of the pose coordinates ('m' or 'rad')."""
    return [c.unit for c in mech.spec.pose.coordinates]


def actuator_units(mech, lu="m") -> list[str]:
    """Units of the actuator displacements: ``lu`` for sliders, 'rad' for revolute actuators."""
    return [lu if lb.actuated_type == "P" else "rad" for lb in mech.spec.limbs if lb.actuated]


def geometry(mech, args, length: LengthUnit):
    """The geometry of ``--param`` (and simulate's --a, --b, --l3), lengths in ``length``."""
    given = dict(getattr(args, "param", []) or [])
    for legacy in ("a", "b", "l3"):
        v = getattr(args, legacy, None)
        if v is not None:
            given[legacy] = v
    units = {p.name: p.unit for p in mech.spec.parameters}
    for name in given:
        if name not in units:
            raise UsageError(f"{mech.name} has no parameter {name!r} (parameters: {', '.join(mech.parameters)})")
    given = {k: v * length.scale if units[k] == "m" else v for k, v in given.items()}
    try:
        return mech.geometry(**given)  # positive, and the description's [[conditions]] (3-PRS: |b - a| < l3)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def per_actuator(mech, vals, opt: str, factors=1.0, positive=False, default=None):
    """Limits given as one value for every actuator or one per actuator (``opt V[,V,...]``):
    an array of ``mech.f`` values times ``factors`` (to SI); ``default`` when not given.
    ``positive``: every value must be > 0."""
    if vals is None:
        return default
    if len(vals) not in (1, mech.f) or (positive and min(vals) <= 0):
        need = (f"one positive value or {mech.f} (one per actuator), got {vals}" if positive
                else f"1 or {mech.f} values for {mech.name}, got {len(vals)}")
        raise UsageError(f"{opt} needs {need}")
    return np.broadcast_to(np.array(vals, dtype=float), (mech.f,)) * factors


def read_trajectory(mech, path: Path, length: LengthUnit):
    """A trajectory file (columns t and the mechanism's coordinates, lengths in ``length``)."""
    try:
        return read_trajectory_csv(path, length_scale=length.scale, coordinates=mech.coordinates,
                                   units=coordinate_units(mech))
    except TrajectoryFileError as exc:
        raise UsageError(str(exc)) from None


def size_hint(path: Path) -> int:
    """The size of the regular file ``path`` in bytes (a progress-bar weight), 0 for anything
    else: a device or a FIFO is never opened here, the reader refuses it."""
    try:
        return _files.regular_file(path).stat().st_size
    except (FileAccessError, OSError):
        return 0


# --- trajectory.csv -----------------------------------------------------------------
CSV_VALUE_COST_S = 5.5e-7  # formatting one value of trajectory.csv (progress weights)
PLOTS_COST_S = 1.0  # drawing the figures of one run (progress weights)
# Peak memory per value of trajectory.csv of a run of simulate or retime: the motion's arrays, the
# CSV's float array, its formatted text, the joined string and its encoded bytes all alive at
# once.  Measured 83-85 bytes per value (the growth of the peak RSS between 0.2 and 0.4 million
# samples of simulate with and without dynamics, 37 and 25 columns, and of retime); rounded up.
CSV_VALUE_BYTES = 100


def check_samples(mech, n: float, request: str, change: str, extra_columns: int = 0) -> None:
    """Refuse (:func:`parakin.budget.check`, before anything is sampled) a run of ``n`` samples whose
    trajectory.csv (its columns and ``extra_columns``) would not fit in the memory budget."""
    columns = len(csv_columns(mech.coordinates, mech.f)) + extra_columns
    budget.check(n * columns * CSV_VALUE_BYTES, f"{request} ({n:.3g} samples)", change)


def csv_columns(coordinates=("psi", "theta", "z"), f=3) -> list[str]:
    """Header of trajectory.csv: t, g, q, q_dot, q_ddot, v, w, v_dot, w_dot."""
    q = [f"q{i + 1}" for i in range(f)]
    return (["t", *coordinates] + q + [f"{x}_dot" for x in q] + [f"{x}_ddot" for x in q]
            + ["vx", "vy", "vz", "wx", "wy", "wz", "vx_dot", "vy_dot", "vz_dot", "wx_dot", "wy_dot", "wz_dot"])


CSV_COLUMNS = csv_columns()  # the Sprint Z3's


def csv_units(coordinate_units=("rad", "rad", "m"), actuator_units=("m", "m", "m"), length_unit="m") -> list[str]:
    """Units of the columns of :func:`csv_columns`, in its order ('m' coordinates in ``length_unit``)."""
    q = list(actuator_units)
    g = [length_unit if u == "m" else u for u in coordinate_units]
    lu = length_unit
    return (["s", *g] + q + [f"{u}/s" for u in q] + [f"{u}/s^2" for u in q]
            + [f"{lu}/s"] * 3 + ["rad/s"] * 3 + [f"{lu}/s^2"] * 3 + ["rad/s^2"] * 3)


def dynamics_columns(f=3, motor=False) -> list[str]:
    """CSV columns the dynamics adds: forces f1.. [N or N m], powers p1.. [W], and with a
    transmission motor torques tau_m1.. [N m] and speeds n_m1.. [rpm]."""
    names = ["f", "p"] + (["tau_m", "n_m"] if motor else [])
    return [f"{x}{i + 1}" for x in names for i in range(f)]


def csv_bytes(mech, traj, m, length: LengthUnit, extra=(), advance=None) -> bytes:
    """trajectory.csv: the kinematic columns, then ``extra`` (header cells with their units,
    (n, c) array) in SI units; every header cell is ``name[unit]``.  ``advance(fraction)``
    is told the progress (formatting 1e6 values takes about half a second)."""
    k, lu = length.k, length.name
    g_scale = length.from_si(coordinate_units(mech))
    q_units = actuator_units(mech, lu)
    q_scale = length.from_si(actuator_units(mech))
    cols = [traj.t[:, None], traj.g * g_scale, m.q * q_scale, m.q_a_dot * q_scale, m.q_a_ddot * q_scale,
            m.twist[:, :3] * k, m.twist[:, 3:], m.acceleration[:, :3] * k, m.acceleration[:, 3:]]
    cols += [arr for _, arr in extra]
    data = np.hstack(cols) + 0.0  # + 0.0 turns -0.0 into 0.0
    units = csv_units(coordinate_units(mech), q_units, lu)
    header = [with_unit(n, u) for n, u in zip(csv_columns(mech.coordinates, mech.f), units, strict=True)]
    parts = [",".join(header + [n for names, _ in extra for n in names]) + "\n"]
    row = ",".join(["%.17g"] * data.shape[1])  # round-trips every float64 exactly
    step = 20000
    for s in range(0, len(data), step):
        parts.append("".join(row % tuple(r) + "\n" for r in data[s:s + step].tolist()))
        if advance is not None:
            advance(min(s + step, len(data)) / len(data))
    return "".join(parts).encode()


# --- the output folder ----------------------------------------------------------------
# every file a command writes into its --out folder: only these names are ever removed as
# an earlier run's stale outputs (and only while they hold what that run wrote)
SIMULATE_OUTPUTS = ("trajectory.csv", "summary.txt", "summary.json", "fig4a_actuated_joints.png",
                    "fig4b_reference_point_linear.png", "fig4c_platform_angular.png",
                    "dynamics_forces_powers.png", "motor_torque_speed.png")
RETIME_OUTPUTS = ("trajectory.csv", "summary.txt", "summary.json", "retime_limits.png", "retime_phase_plane.png")
WORKSPACE_OUTPUTS = ("workspace.npz", "slices_condition.png", "slices_transmission.png", "slices_pivot_ratio.png",
                     "slices_speed_translation.png", "slices_speed_rotation.png",
                     "slices_acceleration_translation.png", "slices_acceleration_rotation.png",
                     "slices_force_hold.png", "slices_force_acceleration_translation.png",
                     "slices_force_acceleration_rotation.png", "slices_stroke_margin.png",
                     "slices_joint_margin.png", "slices_stiffness_translation.png",
                     "slices_stiffness_rotation.png", "slices_stiffness_tool_axial.png",
                     "slices_stiffness_tool_lateral.png", "slices_lowest_frequency.png")
CONTROL_OUTPUTS = ("control.csv", "summary.txt", "summary.json", "control_tracking_error.png", "control_forces.png")
IDENTIFY_OUTPUTS = ("identified_inertia.toml", "parameters.csv", "summary.txt", "summary.json", "identify_fit.png",
                    "exciting_trajectory.csv")
OUTPUTS = frozenset(SIMULATE_OUTPUTS + RETIME_OUTPUTS + WORKSPACE_OUTPUTS + CONTROL_OUTPUTS + IDENTIFY_OUTPUTS)


MAX_FIGURE_BYTES = 256 << 20  # a figure read back from the private folder it was drawn in (PNGs of ~100 KiB)


def figures(draw: Callable[[Path], Sequence[Path]]) -> dict[str, bytes]:
    """The figures ``draw(folder)`` writes into a temporary folder (it returns their paths),
    name -> bytes; without matplotlib a :class:`UsageError` that says how to get it."""
    try:
        with tempfile.TemporaryDirectory() as tmp:
            return {p.name: _files.read_bytes(p, limit=MAX_FIGURE_BYTES, what="figure") for p in draw(Path(tmp))}
    except ImportError:
        raise UsageError("plots need matplotlib: pip install 'parakin[plot]' (or use --no-plots)") from None


def write_results(out: Path, files: dict[str, bytes], info: dict, summary: str, stages: Stages | None = None) -> None:
    """The end of a run: ``info`` as summary.json, with the list of ``files`` (name -> sha256) so that a
    later run into the same folder removes those it does not write again; every file written at
    once (:func:`_write_atomically`); then ``summary`` and what was written on stdout.  A NaN or
    infinite value in ``info`` is a :class:`UsageError` and nothing is written (:func:`finite_summary`)."""
    finite_summary(info)  # every command's: a summary reports numbers, never NaN or inf
    info["files"] = {name: hashlib.sha256(data).hexdigest() for name, data in sorted(files.items())}
    files["summary.json"] = (json.dumps(info, indent=1, allow_nan=False) + "\n").encode()
    if stages is not None:
        stages.start("writing")
    _write_atomically(out, files)
    if stages is not None:
        stages.finish()
    sys.stdout.write(summary)
    sys.stdout.write(f"\nwrote {', '.join(sorted(files))} to {out}/\n")


def _write_bytes(fh, data: bytes) -> None:
    """The one place result bytes are written (tests make it fail: disk full)."""
    fh.write(data)


# --- signals: one handler, that defers while the results are put in place ----------------
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _SignalState:
    """``pending``: a list while signals are deferred (:func:`_signals_deferred`), else None;
    ``written``: the output folder once a result set is completely in place (for the message);
    ``received``: the first signal of the run, kept even if the exception raised for it is lost
    (raised inside a finalizer, say, where Python only prints it), so the run still exits 128 + n."""

    pending: list[int] | None = None
    written: Path | None = None
    received: int | None = None


_SIGNAL_STATE = _SignalState()


def on_signal(signum, frame) -> None:
    """The SIGINT/SIGTERM handler of the ``parakin`` command (installed by
    :func:`parakin.cli.app.main` for the whole run): raise :class:`Interrupted`, or, while
    the results are being renamed into place, record the signal for the end of that.

    One handler that consults a flag, rather than handlers swapped in and out around the
    renames: a signal that arrives while handlers are being swapped then still finds the
    right one."""
    if _SIGNAL_STATE.received is None:
        _SIGNAL_STATE.received = signum
    if _SIGNAL_STATE.pending is not None:
        _SIGNAL_STATE.pending.append(signum)
        return
    raise Interrupted(signum, written=_SIGNAL_STATE.written)


def begin_run() -> None:
    """The start of a command (inside its ``try``): a signal deferred while the handlers were
    being installed is raised now; nothing is written yet."""
    pending, _SIGNAL_STATE.pending = _SIGNAL_STATE.pending, None
    _SIGNAL_STATE.written = None
    _SIGNAL_STATE.received = pending[0] if pending else None
    if pending:
        raise Interrupted(pending[0])


@contextlib.contextmanager
def _signals_deferred():
    """SIGINT/SIGTERM wait until the block is done, then raise :class:`Interrupted`.

    Python runs signal handlers in the main thread between bytecodes, so a handler that
    only records the signal defers it reliably.  Outside the command (the Python API,
    tests) :func:`on_signal` is installed for the block; nested blocks defer once."""
    state = _SIGNAL_STATE
    if threading.current_thread() is not threading.main_thread() or state.pending is not None:
        yield  # not the main thread (signals are not ours to handle), or already deferring
        return
    state.pending = []  # from here on_signal records instead of raising
    swapped = {}
    try:
        for s in SIGNALS:
            if signal.getsignal(s) is not on_signal:
                swapped[s] = signal.signal(s, on_signal)
        yield
    finally:
        for s, handler in swapped.items():
            signal.signal(s, handler)  # (runs any signal still to be handled first: recorded)
        pending, state.pending = state.pending, None
    if pending:
        raise Interrupted(pending[0], written=state.written)


# --- the result set -----------------------------------------------------------------------
MAX_SUMMARY_BYTES = 64 << 20
"""An earlier run's ``summary.json`` read to find its stale outputs: a few KiB (a geometry sweep's
attrs, some MiB); a larger one is not parakin's and counts as no earlier run."""

MAX_STALE_BYTES = 1 << 30
"""An earlier output hashed to see whether it is still what that run wrote: a larger one is kept
(never removed) rather than read whole into memory."""


def _earlier_outputs(out: Path) -> dict[str, str]:
    """Files an earlier run wrote into ``out``, name -> sha256, from its summary.json.

    Only names parakin writes count, and only regular files still holding what that run
    wrote: a user's own or edited file is never treated as stale.  Every read is bounded and
    of regular files only (:mod:`parakin.files`): a summary.json that links to /dev/zero is
    no earlier run."""
    try:
        text = _files.read_text(out / "summary.json", limit=MAX_SUMMARY_BYTES, what="earlier summary.json")
        recorded = json.loads(text).get("files", {})
    except (FileAccessError, ValueError, AttributeError, RecursionError):
        return {}
    if not isinstance(recorded, dict):
        return {}
    stale = {}
    for name, digest in recorded.items():
        if name in OUTPUTS and name != "summary.json" and isinstance(digest, str):
            try:
                data = _files.read_bytes(out / name, limit=MAX_STALE_BYTES, what="earlier output")
            except FileAccessError:
                continue
            if hashlib.sha256(data).hexdigest() == digest:
                stale[name] = digest
    return stale


def _check_targets(out: Path, names) -> None:
    """Refuse (one line, nothing written) a result file that is an existing symbolic link or
    not a regular file: the result set never writes through a link."""
    if out.is_symlink() and not out.is_dir():
        raise UsageError(f"{out} is a symbolic link that does not lead to a folder; choose another --out")
    for name in names:
        _files.checked_output(out / name, "result file")


def _write_atomically(out: Path, files: dict[str, bytes]) -> None:
    """Write the result set: every file to a temporary ``.part`` name first,
    then rename them all and remove the files of an earlier run that this
    run does not write (its figures after ``--no-plots``, say).

    The renames run with SIGINT/SIGTERM deferred, so an interrupted run
    leaves either the earlier result set or the whole new one; a failed
    write (disk full) leaves the earlier one and no ``.part`` file.  A result
    file that is a symbolic link is refused before anything is written."""
    _check_targets(out, files)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create the output folder {out}: {exc.strerror or exc}; nothing written") from None
    umask = os.umask(0)
    os.umask(umask)
    stale = {n: d for n, d in _earlier_outputs(out).items() if n not in files}
    staged = []
    try:
        try:
            for name, data in files.items():
                with _signals_deferred():  # a signal between creating and recording would leave a .part file
                    fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".part")
                    staged.append((tmp, out / name))  # before writing: removed below whatever happens
                    fh = os.fdopen(fd, "wb")
                with fh:
                    _write_bytes(fh, data)
                os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
        except OSError as exc:
            hint = "; free disk space or choose another --out" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else ""
            raise UsageError(f"cannot write the results to {out}/: {exc.strerror or exc}{hint}; "
                             "nothing written") from None
        with _signals_deferred():
            for tmp, final in staged:
                os.replace(tmp, final)
            for name in stale:
                with contextlib.suppress(OSError):
                    (out / name).unlink()
            _SIGNAL_STATE.written = out
    finally:
        with _signals_deferred():  # a second signal must not leave a .part file behind
            for tmp, _ in staged:
                with contextlib.suppress(OSError):
                    os.remove(tmp)  # (gone after its rename)
            with contextlib.suppress(OSError):
                if created and not any(out.iterdir()):
                    out.rmdir()  # a folder this run created for nothing


def finite_summary(info, where="summary") -> None:
    """A usage error naming the first value of summary.json that is NaN or infinite (never
    written: a summary reports numbers, NaN marks only masked samples of the CSV)."""
    if isinstance(info, dict):
        for key, value in info.items():
            finite_summary(value, f"{where}.{key}")
    elif isinstance(info, (list, tuple)):
        for i, value in enumerate(info):
            finite_summary(value, f"{where}[{i}]")
    elif isinstance(info, float) and not math.isfinite(info):
        raise UsageError(f"{where} is {info!r}: a result too large for double precision, or no valid sample to "
                         "compute it from; check the magnitudes and units of the inputs (nothing written)")
