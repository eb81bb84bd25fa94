"""A synthesis as the designer writes it: the design file (TOML) and its checked form.

::

    mechanism = "prs3"              # a built-in's name or a description file's path

    [variables]                     # the parameters to choose, with bounds [m or rad]
    b = [0.20, 0.40]
    l3 = [0.45, 0.65]

    [fixed]                         # optional: other parameters' values (else the defaults)
    a = 0.25

    [task]                          # a box of poses (one range per coordinate, or a value)
    psi = [-3.14159, 3.14159]
    theta = [0.0, 0.3]
    z = [0.55, 0.70]
    samples = 200                   # Latin hypercube samples of the box (seeded)
    seed = 0
    # points = [[psi, theta, z], ...]   instead: the poses themselves

    [objective]                     # or [[objectives]] with weight = ..., summed
    name = "condition"
    aggregate = "pmean"             # or "logsumexp"
    p = 8.0

    [constraints]
    reach_margin = 0.05             # every reach measure at least this
    joint_limits = true
    condition_max = 20.0            # the smooth condition number at every sample

    [solver]
    starts = 8                      # Latin hypercube starts in the bounds
    seed = 1
    threads = 1
    max_iter = 300
    tol = 1e-10
    hessian = "limited-memory"      # or "exact"
    jit = false                     # true: compile the NLP to C first (~10 s; from ~500 samples on)

Every length is in metres, every angle in radians, as in the descriptions.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from parakin import files
from parakin.design.objectives import OBJECTIVES

__all__ = ["MAX_DESIGN_BYTES", "MAX_SAMPLES", "MAX_STARTS", "Constraints", "DesignSpec", "Solver", "Task",
           "TaskTrajectory",
           "design_spec", "read_design"]

MAX_DESIGN_BYTES = 1 << 20
"""A design file is a few hundred bytes; a list of task points a few hundred KiB at most."""
MAX_SAMPLES = 100_000
"""Task samples: each one is a few kB of the NLP's expression graph and its derivatives."""
MAX_STARTS = 1000

_SECTIONS = {"mechanism", "variables", "fixed", "task", "trajectory", "objective", "objectives", "constraints",
             "solver"}


@dataclass(frozen=True)
class Task:
    """The task workspace: a box (``ranges``, Latin hypercube ``samples``) or ``points``."""

    ranges: dict = field(default_factory=dict)
    samples: int = 200
    seed: int = 0
    points: tuple | None = None


@dataclass(frozen=True)
class TaskTrajectory:
    """The task trajectory of the trajectory objectives (``force``): the paper's Sprint Z3 motion
    (``preset = "sprint-z3"``, optionally at another ``theta`` [rad] and ``z`` [m]) or a CSV file
    (``csv``, read as ``parakin simulate --trajectory`` reads it), at ``samples`` evenly spaced
    times (the CSV's rows: every k-th)."""

    preset: str | None = "sprint-z3"
    csv: str | None = None
    samples: int = 100
    theta: float | None = None
    z: float | None = None


@dataclass(frozen=True)
class Constraints:
    """The constraint families' settings (see :mod:`parakin.design.problem`)."""

    reach_margin: float = 0.0
    joint_limits: bool = True
    limits: Any = None
    condition_max: float | None = None
    condition_k: int = 8


@dataclass(frozen=True)
class Solver:
    """The multi-start: ``starts`` Latin hypercube starts on ``threads`` threads or a dask ``client``."""

    starts: int = 8
    seed: int = 1
    threads: int = 1
    max_iter: int = 300
    tol: float = 1e-10
    hessian: str = "limited-memory"
    jit: bool = False


@dataclass(frozen=True)
class DesignSpec:
    """A checked synthesis.

    Attributes
    ----------
    mechanism : str
        A built-in's name or a description's path.
    variables : dict of str to (float, float)
        Decision variables and their bounds [m or rad].
    fixed : dict of str to float
        Other parameters' values (the rest keep the description's defaults).
    task : Task
    objectives : tuple of (str, float, dict)
        ``(name, weight, options)``: the objective is their weighted sum.
    constraints : Constraints
    solver : Solver
    """

    mechanism: str
    variables: dict
    fixed: dict
    task: Task
    objectives: tuple
    constraints: Constraints
    solver: Solver
    trajectory: TaskTrajectory | None = None


def _number(value: Any, what: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not lo <= value <= hi:
        raise ValueError(f"design: {what} must be a finite number in [{lo:g}, {hi:g}], got {value!r}")
    return float(value)


def _count(value: Any, what: str, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= hi:
        raise ValueError(f"design: {what} must be a whole number from 1 to {hi}, got {value!r}")
    return value


def _table(data: Mapping, key: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise ValueError(f"design: [{key}] must be a table, got {type(value).__name__}")
    return dict(value)


def _unknown(table: Mapping, allowed, where: str) -> None:
    extra = set(table) - set(allowed)
    if extra:
        raise ValueError(f"design: unknown key(s) {', '.join(sorted(extra))} in {where} "
                         f"(allowed: {', '.join(sorted(allowed))})")


def _variables(data: Mapping) -> dict:
    out = {}
    for name, bounds in _table(data, "variables").items():
        if not isinstance(bounds, (list, tuple)) or len(bounds) != 2:
            raise ValueError(f"design: variable {name} must be [lower, upper], got {bounds!r}")
        lo, hi = (_number(b, f"variable {name}'s bound") for b in bounds)
        if not lo < hi:
            raise ValueError(f"design: variable {name}: lower bound {lo:g} must be below the upper {hi:g}")
        out[name] = (lo, hi)
    if not out:
        raise ValueError("design: [variables] names no parameter to choose (e.g. l3 = [0.45, 0.65])")
    return out


def _task(data: Mapping) -> Task:
    t = _table(data, "task")
    samples = _count(t.pop("samples", 200), "task samples", MAX_SAMPLES)
    seed = _count(t.pop("seed", 0) + 1, "task seed + 1", 2**31) - 1
    points = t.pop("points", None)
    if points is not None:
        if t:
            raise ValueError(f"design: [task] has points and ranges ({', '.join(sorted(t))}): give one of them")
        if not isinstance(points, list) or not 1 <= len(points) <= MAX_SAMPLES:
            raise ValueError(f"design: task points must be a list of 1 to {MAX_SAMPLES} poses")
        return Task({}, len(points), seed, tuple(tuple(_number(v, "a task point's coordinate") for v in p)
                                                 if isinstance(p, list) else p for p in points))
    ranges = {}
    for name, r in t.items():
        r = [r, r] if isinstance(r, (int, float)) and not isinstance(r, bool) else r
        if not isinstance(r, list) or len(r) != 2:
            raise ValueError(f"design: task {name} must be [min, max] or one value, got {r!r}")
        lo, hi = (_number(v, f"task {name}") for v in r)
        if lo > hi:
            raise ValueError(f"design: task {name}: min {lo:g} is above max {hi:g}")
        ranges[name] = (lo, hi)
    return Task(ranges, samples, seed, None)


def _objectives(data: Mapping) -> tuple:
    if "objective" in data and "objectives" in data:
        raise ValueError("design: give [objective] or [[objectives]], not both")
    items = data.get("objectives", [data.get("objective", {"name": "condition"})])
    if not isinstance(items, list) or not items or not all(isinstance(o, Mapping) for o in items):
        raise ValueError("design: [[objectives]] must be a list of tables with a name")
    out = []
    for o in items:
        o = dict(o)
        name = o.pop("name", None)
        if name not in OBJECTIVES:
            raise ValueError(f"design: objective {name!r} is unknown (objectives: {', '.join(OBJECTIVES)})")
        weight = _number(o.pop("weight", 1.0), f"objective {name}'s weight", 0.0)
        entry = OBJECTIVES[name]
        _unknown(o, entry.options, f"objective {name}")
        out.append((name, weight, {**entry.options, **o}))
    return tuple(out)


def _trajectory(data: Mapping, base: Path | None) -> TaskTrajectory | None:
    if "trajectory" not in data:
        return None
    t = _table(data, "trajectory")
    _unknown(t, {"preset", "csv", "samples", "theta", "z"}, "[trajectory]")
    csv = t.get("csv")
    preset = t.get("preset", None if csv else "sprint-z3")
    if (csv is None) == (preset is None):
        raise ValueError("design: [trajectory] needs preset = \"sprint-z3\" or csv = \"path.csv\", one of them")
    if preset is not None and preset != "sprint-z3":
        raise ValueError(f"design: trajectory preset must be 'sprint-z3', got {preset!r}")
    if csv is not None:
        if not isinstance(csv, str) or not csv:
            raise ValueError(f"design: trajectory csv must be a file path, got {csv!r}")
        if base is not None and not Path(csv).is_absolute():
            csv = str(base / csv)
    theta, z = t.get("theta"), t.get("z")
    return TaskTrajectory(preset, csv, _count(t.get("samples", 100), "trajectory samples", MAX_SAMPLES),
                          None if theta is None else _number(theta, "trajectory theta"),
                          None if z is None else _number(z, "trajectory z"))


def _constraints(data: Mapping) -> Constraints:
    c = _table(data, "constraints")
    _unknown(c, {"reach_margin", "joint_limits", "limits", "condition_max", "condition_k"}, "[constraints]")
    cmax = c.get("condition_max")
    k = c.get("condition_k", 8)
    if isinstance(k, bool) or not isinstance(k, int) or k < 1 or k & (k - 1):
        raise ValueError(f"design: condition_k must be a power of two (1, 2, 4, 8, ...), got {k!r}")
    if not isinstance(c.get("joint_limits", True), bool):
        raise ValueError("design: joint_limits must be true or false")
    return Constraints(_number(c.get("reach_margin", 0.0), "reach_margin", 0.0, 1.0),
                       c.get("joint_limits", True), c.get("limits"),
                       None if cmax is None else _number(cmax, "condition_max", 1.0), k)


def _solver(data: Mapping) -> Solver:
    s = _table(data, "solver")
    _unknown(s, {"starts", "seed", "threads", "max_iter", "tol", "hessian", "jit"}, "[solver]")
    if not isinstance(s.get("jit", False), bool):
        raise ValueError("design: solver jit must be true or false")
    if s.get("hessian", "limited-memory") not in ("limited-memory", "exact"):
        raise ValueError(f"design: solver hessian must be 'limited-memory' or 'exact', got {s['hessian']!r}")
    return Solver(_count(s.get("starts", 8), "solver starts", MAX_STARTS),
                  _count(s.get("seed", 1) + 1, "solver seed + 1", 2**31) - 1,
                  _count(s.get("threads", 1), "solver threads", 256),
                  _count(s.get("max_iter", 300), "solver max_iter", 100_000),
                  _number(s.get("tol", 1e-10), "solver tol", 1e-14, 1e-2), s.get("hessian", "limited-memory"),
                  s.get("jit", False))


def design_spec(data: Mapping, base: Path | None = None) -> DesignSpec:
    """A design (the mapping a design file holds) checked.

    Parameters
    ----------
    data : mapping
        As in the module's example.
    base : Path, optional
        The folder relative paths (``mechanism``, ``[trajectory] csv``) are taken from.

    Returns
    -------
    DesignSpec

    Raises
    ------
    ValueError
        One line naming the key to change.
    """
    _unknown(data, _SECTIONS, "the design")
    mechanism = data.get("mechanism", "prs3")
    if not isinstance(mechanism, str) or not mechanism:
        raise ValueError(f"design: mechanism must be a name or a description's path, got {mechanism!r}")
    fixed = {k: _number(v, f"fixed {k}") for k, v in _table(data, "fixed").items()}
    objectives = _objectives(data)
    trajectory = _trajectory(data, base)
    needs = [name for name, _, _ in objectives if OBJECTIVES[name].over == "trajectory"]
    if needs and trajectory is None:
        raise ValueError(f"design: objective {needs[0]} needs a [trajectory] (preset = \"sprint-z3\" or csv = ...)")
    return DesignSpec(mechanism, _variables(data), fixed, _task(data), objectives, _constraints(data),
                      _solver(data), trajectory)


def read_design(path: str | Path) -> DesignSpec:
    """Read and check a design file (TOML, at most :data:`MAX_DESIGN_BYTES`).

    A relative ``mechanism`` path is taken relative to the design file's folder.
    """
    text = files.read_text(path, limit=MAX_DESIGN_BYTES, what="design file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"design: {path}: not valid TOML: {exc}") from None
    mech = data.get("mechanism")
    if isinstance(mech, str) and mech.endswith(".toml") and not Path(mech).is_absolute():
        data["mechanism"] = str(Path(path).parent / mech)
    return design_spec(data, Path(path).parent)
