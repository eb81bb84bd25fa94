"""Run-time inertial parameters of a mechanism's bodies: defaults, overrides, checks.

The generated dynamics evaluators take the inertia as an input (like the
geometry), so changing a mass needs no regeneration.  Per body, the standard
10 parameters

    pi_b = (m, m c_x, m c_y, m c_z, Ixx, Ixy, Ixz, Iyy, Iyz, Izz)

with the first moment and the inertia tensor about the BODY ORIGIN, on the
BODY AXES (the frame the description gives the body: the platform's is O'
with axes R), stacked in the order of :attr:`MechanismSpec.bodies` (the
platform first, then each limb's links from the base): ``10 * n_bodies``
values.

Sources, in order of precedence: an explicit pi vector; overrides (a dict by
body name, or an inertia file); the description's values, which are
expressions of the geometry parameters evaluated with the current geometry.

An inertia file (TOML; untrusted input: parsed with :mod:`tomllib`, every
value through the description's expression language, nothing executed)::

    [bodies.platform]
    mass = 62.0                      # kg
    com = [0, 0, 0.12]               # m, body axes, from the body origin
    inertia = { diag = [2.6, 2.6, 1.3] }   # kg m^2 about the com, body axes

    [bodies."rod 1"]
    mass = 5.5                       # missing keys keep the description's value

    [transmission]                   # optional, motor sizing (parakin.dynamics.motor), not inertia
    lead = 0.020                     # m/rev, one value for every actuator or a list
    efficiency = 0.9

Checks (:class:`InertiaError`, a ValueError naming the body): finite mass
>= 0 (0 only for a body with zero inertia: a link neglected), finite com,
mass, com and inertia within their plausible ranges (:data:`PLAUSIBLE`, with the
reason for each bound), inertia about the com symmetric, positive semi-definite and satisfying the
triangle inequalities of its principal moments (each at most the sum of the
other two), within a relative tolerance of 1e-9 of its trace (rounding of
values computed by hand or by CAD).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from parakin import files
from parakin.errors import FileAccessError
from parakin.formulas.backend import NUMPY
from parakin.mechanisms.bodies import inertia_table
from parakin.mechanisms.expr import ExprError
from parakin.mechanisms.spec import DescriptionError

__all__ = ["InertiaError", "PLAUSIBLE", "plausible", "inertial_parameters", "body_inertia", "body_parameters",
           "load_inertia_file", "MAX_FILE_BYTES"]

MAX_FILE_BYTES = 1_000_000  # an inertia file lists a few bodies; refuse anything huge
_TOL = 1e-9  # relative to the trace: rounding of hand/CAD values, far below any real violation


class InertiaError(ValueError):
    """Inertial parameters are invalid (the message names the body and why)."""


#: The physically plausible range of every dynamics input: ``quantity: (low, high, unit, why)``.
#: A value outside is refused in one line naming where it came from (a typo like 1e308 or a
#: unit slip, not a machine).  The ends are generous; with every input at its end at once the
#: dynamics and motor sizing of the Sprint Z3 motion stay finite (tests/test_finite_results.py),
#: and a result that overflows all the same (absurd rates in a trajectory) is an error naming it.
#: Vectors: each component.
PLAUSIBLE = {
    "mass": (1e-6, 1e5, "kg", "1 mg (a sensor, a thin link) to 100 t (the largest machine tools' moving "
             "parts); 0 for a neglected link"),
    "com": (-1e2, 1e2, "m", "the centre of mass within 100 m of the body origin (a machine of that size)"),
    "inertia": (0.0, 1e6, "kg m^2", "each entry of the inertia about the centre of mass: 100 t at 3 m is 9e5"),
    "lead": (1e-5, 1.0, "m/rev", "10 um/rev (a micrometer screw) to 1 m/rev (a rack or belt stated as a lead)"),
    "ratio": (1e-2, 1e4, "", "motor revolutions per screw (or joint) revolution: a 1:100 step-up to a "
              "10000:1 multi-stage reduction"),
    "efficiency": (1e-2, 1.0, "", "1% (below that the drive is a brake, and k f / eta grows without bound) "
                   "to lossless"),
    "rotor_inertia": (0.0, 1e2, "kg m^2", "the largest servo rotors are near 1 kg m^2; 100 leaves room for "
                      "lumped screws and couplings"),
    "gravity": (-1e3, 1e3, "m/s^2", "up to 100 g (a centrifuge test) on each base axis; 0 in space"),
    "force": (-1e7, 1e7, "N", "an external or tool force: a 1000 t press"),
    "moment": (-1e9, 1e9, "N m", "an external moment about O': the largest force at the farthest point gives "
               "at most 3e8 (17.3 m times 1.73e7 N)"),
    "point": (-1e1, 1e1, "m", "where a force acts, within 10 m of O'"),
}


def plausible(quantity: str, value, where: str, error: type[Exception] = ValueError) -> None:
    """Raise ``error`` (one line naming ``where``, the range and why) unless every entry of
    ``value`` lies in the range of :data:`PLAUSIBLE` for ``quantity`` (NaN and infinity are refused).

    Parameters
    ----------
    quantity : str
        A key of :data:`PLAUSIBLE`.
    value : float or array_like
        In the quantity's SI unit.
    where : str
        What to change: the file, table and key, the option, or the argument.
    error : type
        The exception to raise (a ValueError subclass).
    """
    lo, hi, unit, why = PLAUSIBLE[quantity]
    arr = np.asarray(value, dtype=float)
    with np.errstate(invalid="ignore"):
        inside = bool(np.all((arr >= lo) & (arr <= hi)))
    if not inside:
        bad = arr.flat[int(np.argmin((arr >= lo) & (arr <= hi)))] if arr.size else arr
        u = f" {unit}" if unit else ""
        raise error(f"{where}: {float(bad):.6g}{u} is outside the plausible range [{lo:g}, {hi:g}]{u} ({why})")


def body_parameters(mass: float, com, inertia) -> np.ndarray:
    """The 10 parameters (m, m c, I about the body origin) from mass, com and inertia about the com.

    Parameters
    ----------
    mass : float [kg]
    com : array_like, shape (3,) [m], body axes
    inertia : array_like, shape (3, 3) [kg m^2], about the com, body axes

    Returns
    -------
    pi : ndarray, shape (10,)
        ``(m, m cx, m cy, m cz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz)``, inertia about
        the origin ``I_c + m (|c|^2 1 - c c^T)`` (parallel axes).
    """
    c = np.asarray(com, dtype=float)
    Io = np.asarray(inertia, dtype=float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([mass, *(mass * c), Io[0, 0], Io[0, 1], Io[0, 2], Io[1, 1], Io[1, 2], Io[2, 2]])


def body_inertia(pi) -> tuple[float, np.ndarray, np.ndarray]:
    """Inverse of :func:`body_parameters`: (mass, com (3,), inertia about the com (3, 3))."""
    pi = np.asarray(pi, dtype=float)
    m = pi[0]
    c = pi[1:4] / m if m != 0 else np.zeros(3)
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz = pi[4:10]
    Io = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    return m, c, Io - m * (c @ c * np.eye(3) - np.outer(c, c))


def check_body(name: str, mass, com, inertia, where: str = "") -> None:
    """Raise :class:`InertiaError` unless (mass, com, inertia about the com) is physical and
    plausible (:data:`PLAUSIBLE`); ``where`` (the file or argument) starts the messages."""
    if where:
        try:
            check_body(name, mass, com, inertia)
        except InertiaError as exc:
            raise InertiaError(f"{where}: {exc}") from None
        return
    m = float(mass)
    c = np.asarray(com, dtype=float)
    I = np.asarray(inertia, dtype=float)
    if not math.isfinite(m) or m < 0:
        raise InertiaError(f"body {name!r}: mass must be a finite number >= 0 [kg], got {m!r}")
    if m != 0:
        plausible("mass", m, f"body {name!r}: mass", InertiaError)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise InertiaError(f"body {name!r}: com must be 3 finite numbers [m], got {c.tolist()!r}")
    plausible("com", c, f"body {name!r}: com", InertiaError)
    if I.shape != (3, 3) or not np.all(np.isfinite(I)):
        raise InertiaError(f"body {name!r}: inertia must be a finite 3x3 matrix [kg m^2]")
    plausible("inertia", np.abs(I), f"body {name!r}: inertia", InertiaError)
    scale = max(float(np.abs(I).max()), 1e-300)
    if np.abs(I - I.T).max() > _TOL * scale:
        raise InertiaError(f"body {name!r}: the inertia tensor is not symmetric: {I.tolist()}")
    if m == 0:
        if np.abs(I).max() > 0:
            raise InertiaError(f"body {name!r}: a body of mass 0 must have zero inertia, got {I.tolist()}")
        return
    lam = np.linalg.eigvalsh((I + I.T) / 2)
    tol = _TOL * max(float(np.sum(np.abs(lam))), 1e-300)
    if lam[0] < -tol:
        raise InertiaError(f"body {name!r}: the inertia about the centre of mass is not positive semi-definite "
                           f"(principal moments {lam.tolist()} kg m^2)")
    if lam[2] > lam[0] + lam[1] + tol:
        raise InertiaError(f"body {name!r}: the principal moments {lam.tolist()} kg m^2 violate the triangle "
                           f"inequality ({lam[2]:.6g} > {lam[0]:.6g} + {lam[1]:.6g}): no mass distribution has them")


def _evaluate(where, mass, com, inertia, geometry: dict):
    try:
        m = mass.evaluate(geometry, NUMPY)
        c = [e.evaluate(geometry, NUMPY) for e in com]
        I = [[e.evaluate(geometry, NUMPY) for e in row] for row in inertia]
    except ExprError as exc:
        raise InertiaError(f"{where}: {exc}") from None
    if isinstance(m, tuple) or any(isinstance(x, tuple) for x in c) or any(isinstance(x, tuple) for r in I for x in r):
        raise InertiaError(f"{where}: mass, com and inertia entries must be scalars")
    with np.errstate(all="ignore"):
        return float(m), np.array(c, dtype=float), np.array(I, dtype=float)


def load_inertia_file(path) -> dict:
    """Read an inertia file (TOML, see the module docstring): ``{body name: table}``.

    The file may also hold a ``[transmission]`` table (motor sizing, read by
    :func:`parakin.dynamics.motor.transmission_file`); it is ignored here."""
    return {str(k): v for k, v in read_inertia_toml(path).get("bodies", {}).items()}


def read_inertia_toml(path) -> dict:
    """An inertia file's tables, checked for size and keys: ``{"bodies": {...}, "transmission": {...}}``
    (either may be missing, not both)."""
    path = Path(path)
    try:  # a regular file of at most MAX_FILE_BYTES (a device or a FIFO is refused, never read)
        text = files.read_bytes(path, limit=MAX_FILE_BYTES, what="inertia file").decode("utf-8")
    except FileAccessError as exc:
        raise InertiaError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise InertiaError(f"{path}: cannot read ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InertiaError(f"{path}: not valid TOML ({exc})") from None
    except (RecursionError, MemoryError) as exc:  # arrays or tables nested thousands deep (as load_description)
        raise InertiaError(f"{path}: not readable TOML (nested too deeply: {type(exc).__name__})") from None
    if (set(data) - {"bodies", "transmission"} or not data
            or not all(isinstance(v, dict) for v in data.values())):
        raise InertiaError(f"{path}: expected only [bodies.<name>] tables (and an optional [transmission] "
                           f"table), got keys {sorted(data)}")
    return data


def _plain(value):
    """Numbers, expression strings and (nested) sequences of them as Python floats, str and
    lists (for the expression parser)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        raise InertiaError(f"expected a number, got {value!r}")
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if not isinstance(value, (int, float, np.integer, np.floating)):
        raise InertiaError(f"expected numbers, got {value!r}")
    if not math.isfinite(value):
        raise InertiaError(f"values must be finite, got {value!r}")
    return float(value)


def inertial_parameters(spec, geometry: dict, inertia=None, where: str = "inertia") -> np.ndarray:
    """The stacked pi vector (10 n_bodies,) of a mechanism, checked.

    Parameters
    ----------
    spec : MechanismSpec
        The description (its ``bodies``).
    geometry : dict
        Parameter values [m] the description's inertial expressions are evaluated with.
    inertia : None, dict, str or Path, or array_like of shape (10 n_bodies,)
        None: the description's values.  A dict ``{body name: {"mass": kg,
        "com": (3,) m, "inertia": (3, 3) or {"diag": (3,)} kg m^2}}``
        overriding some keys of some bodies (com and inertia about the com on
        body axes; numbers, or expression strings of the geometry
        parameters).  A path: an inertia file (same tables).  An array: the pi
        vector itself (checked).

    Returns
    -------
    pi : ndarray, shape (10 n_bodies,)

    Raises
    ------
    InertiaError
        Unknown body names or keys, or non-physical values (naming the body).
    """
    bodies = spec.bodies
    if not bodies:
        raise InertiaError(f"{spec.name}: the description declares no bodies ([platform], [[limbs.bodies]])")
    names = [b.name for b in bodies]
    params = spec.parameter_names
    if inertia is not None and not isinstance(inertia, (dict, str, Path)):
        try:
            pi = np.asarray(inertia)
        except Exception:
            pi = None
        if pi is None or pi.dtype.kind not in "iuf" or pi.shape != (10 * len(bodies),):
            raise InertiaError(f"{where}: expected None, a dict by body name, an inertia file or an array of "
                               f"shape ({10 * len(bodies)},) (10 parameters per body: {', '.join(names)}), got "
                               f"{getattr(pi, 'shape', type(inertia).__name__)}")
        pi = pi.astype(float)
        for k, name in enumerate(names):
            if not np.all(np.isfinite(pi[10 * k:10 * k + 10])):
                raise InertiaError(f"body {name!r}: inertial parameters must be finite")
            plausible("mass", pi[10 * k] if pi[10 * k] != 0 else PLAUSIBLE["mass"][0], f"body {name!r}: mass",
                      InertiaError)  # (before the com m c / m: a tiny mass would overflow it)
            with np.errstate(all="ignore"):  # (m c / m may still overflow: refused below as not finite)
                mci = body_inertia(pi[10 * k:10 * k + 10])
            check_body(name, *mci)
        return pi
    if isinstance(inertia, (str, Path)):
        where = str(inertia)
        overrides = load_inertia_file(inertia)
    else:
        overrides = dict(inertia or {})
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise InertiaError(f"{where}: unknown body name(s) {', '.join(map(repr, unknown))} (bodies: {', '.join(names)})")
    out = []
    for b in bodies:
        mass, com, Ic = b.mass, b.com, b.inertia
        if b.name in overrides:
            table = overrides[b.name]
            w = f"{where}: body {b.name!r}"
            if not isinstance(table, dict) or set(table) - {"mass", "com", "inertia"}:
                raise InertiaError(f"{w}: expected a table with keys mass, com, inertia, got {table!r}")
            try:
                mass, com, Ic = inertia_table(w, _plain(table), params, defaults=(mass, com, Ic))
            except DescriptionError as exc:
                raise InertiaError(str(exc)) from None
            except InertiaError as exc:
                raise InertiaError(f"{w}: {exc}") from None
        m, c, I = _evaluate(f"{where}: body {b.name!r}", mass, com, Ic, geometry)
        check_body(b.name, m, c, I, where=where if b.name in overrides else "")
        out.append(body_parameters(m, c, I))
    return np.concatenate(out)
