"""``parakin export-c``: a self-contained C99 library of one mechanism for controllers.

The folder written holds

* ``<name>_kernels.c``, ``<name>_kernels.h``, ``<name>_forward.c``,
  ``<name>_condition.c``: the generated files, copied byte for byte after
  checking them against MANIFEST.json;
* ``parakin_<name>.h``: the public header: every evaluator as a batch function
  (``n`` samples, sample major) and as a single-sample function (``_1``), each
  argument with its shape and unit, the geometry vector, the joint-limits
  vector with the description's values, the condition number of the unit-scaled
  J, status codes;
* ``parakin_<name>.c``: the one translation unit (the generated files and the
  single-sample wrappers);
* ``main.c`` (an example: inverse kinematics, forward kinematics back, the joint-limit
  check and the condition number at the pose)
  and a ``Makefile`` (``make`` builds ``libparakin_<name>.a`` and ``example``).

The library allocates nothing, has no globals (no mutable state at all: every
function reads only its arguments), is reentrant and needs only ``<math.h>``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from parakin import files
from parakin.core.joint_limits import _stroke_unit, default_limits, limit_names
from parakin.errors import GeneratedArtifactError
from parakin.formulas.backend import backend_of
from parakin.runtime import artifacts
from parakin.runtime.c_status import SHARED
from parakin.runtime.tolerances import FORWARD_MAX_ITERATIONS, FORWARD_TOL

__all__ = ["export_c"]


def _size(shape) -> int:
    n = 1
    for k in shape:
        n *= k
    return n


def _arg_doc(name, shape, text, direction, batch) -> str:
    dims = "".join(f"[{k}]" for k in shape)
    typ = f"double{dims}" if name in SHARED or not batch else f"double[n]{dims}"
    return f"  {name:18s} {direction:3s} {typ:18s} {text}"


def _wrappers(prefix, sigs) -> tuple[list[str], list[str]]:
    """Prototypes (with comments) and definitions of the single-sample functions."""
    protos, defs = [], []
    for name, sig in sigs.items():
        ins = [p for p, _ in sig["inputs"]]
        outs = [p for p, _ in sig["outputs"]]
        params = [f"const double *restrict {p}" for p in ins] + [f"double *restrict out_{p}" for p in outs]
        head = f"void {prefix}{name}_1({', '.join(params)})"
        docs, units = sig["docs"], sig["units"]
        rows = [_arg_doc(p, s, _c_text(docs[p] + (f" [{units[p]}]" if units[p] else "")), "in", False)
                for p, s in sig["inputs"]]
        rows += [_arg_doc(f"out_{p}", s, _c_text(docs[p] + (f" [{units[p]}]" if units[p] else "")), "out", False)
                 for p, s in sig["outputs"]]
        protos.append("/* " + "\n   ".join([f"{_c_text(sig['summary'])} One sample (the batch function with n = 1).",
                                            *rows]) + " */")
        protos.append(head + ";\n")
        call = ", ".join(["1"] + ins + [f"out_{p}" for p in outs])
        defs.append(f"{head}\n{{\n    {prefix}{name}({call});\n}}\n")
    return protos, defs


def _c_text(text: str) -> str:
    """Description text inside a ``/* */`` comment, inert under any C compiler's flags.

    One line of printable ASCII (any other character, newlines included, becomes ``~``);
    no ``*/`` (it would end the comment) nor ``/*`` (``-Werror=comment``); no ``??``
    (``-std=c99`` reads trigraphs: ``??/`` is a backslash); and no backslash at its end
    (with the line's end it would join the next line to the comment)."""
    text = re.sub(r"[^\x20-\x7e]", "~", str(text))
    while "*/" in text or "/*" in text:  # "*/*" -> "* /*" -> "* / *"
        text = text.replace("*/", "* /").replace("/*", "/ *")
    text = re.sub(r"\?(?=\?)", "? ", text)
    return text + " " if text.endswith("\\") else text


def export_c(mechanism, folder) -> list[Path]:
    """Write the standalone C99 library of ``mechanism`` into ``folder``.

    Parameters
    ----------
    mechanism : Mechanism
        A loaded mechanism (:func:`parakin.mechanism.get`).
    folder : path
        Created if missing; the files listed above are replaced, each atomically (a temporary
        file renamed over it).

    Returns
    -------
    files : list of Path
        The files written.

    Raises
    ------
    NotADirectoryError
        ``folder`` exists and is not a folder (other ``OSError``: it cannot be created).
    FileAccessError
        ``folder`` is empty (``""``), or one of the files to write is a symbolic link (refused,
        naming it, before anything is written: a link could point out of ``folder``), or a
        file cannot be written.
    GeneratedArtifactError
        A generated file is missing or does not match MANIFEST.json (or was
        generated before forward kinematics in C).
    """
    folder = files.output_path(folder, "export folder")  # "" would write into the current folder
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{folder} exists and is not a folder")
    key, name = mechanism.key, artifacts.stem(mechanism.key)
    manifest = artifacts.manifest(key)
    if f"{name}/{name}_forward.c" not in manifest["files"]:
        raise GeneratedArtifactError(f"{name}: the generated files predate forward kinematics in C; regenerate them")
    copied = {rel: artifacts.verified_bytes(key, rel) for rel in (f"{name}_kernels.c", f"{name}_kernels.h",
                                                            f"{name}_forward.c", f"{name}_condition.c")}
    sigs = manifest["signatures"]
    prefix = f"parakin_{name}_"
    protos, defs = _wrappers(prefix, sigs)
    limits_doc, limits_values = _limits_doc(mechanism, sigs)
    condition_proto = _condition_prototype(copied[f"{name}_condition.c"].decode(), prefix)
    out = dict(copied)
    out.update({f"parakin_{name}.h": _header(mechanism, name, prefix, sigs, protos, limits_doc, limits_values,
                                               condition_proto).encode(),
                  f"parakin_{name}.c": _translation_unit(name, defs, [_continuous(mechanism, prefix)[1]]).encode(),
                  "main.c": _example(mechanism, name, prefix, sigs, limits_values).encode(),
                  "Makefile": _makefile(name).encode()})
    for rel in out:  # every target first: a link among them is refused before anything is written
        files.checked_output(folder / rel, "exported file")
    folder.mkdir(parents=True, exist_ok=True)
    # each file atomically, never through a link (a link that appears meanwhile is replaced, not followed)
    return [files.write_bytes(folder / rel, data, what="exported file") for rel, data in out.items()]


def _f(sigs) -> int:
    """The number of actuators: the size of inverse kinematics' output ``q``."""
    return dict(sigs["inverse_kinematics"]["outputs"])["q"][0]


def _length_index(mechanism) -> int:
    """The index in the geometry vector of the parameter parakin.kinematics.conditioning takes as L
    by default (the description's characteristic length)."""
    return list(mechanism.parameters).index(mechanism.spec.length)


def _header(mechanism, name, prefix, sigs, protos, limits_doc, limits_values, condition_proto) -> str:
    """``parakin_<name>.h``: the public header."""
    from parakin.derive.newton_c import STATUS_DOC, forward_prototypes  # (derive needs SymPy)

    f = _f(sigs)
    coords = list(mechanism.coordinates)
    ng = len(coords)
    geo_doc = [f"    geometry[{i}] = {_c_text(p.name)} [{_c_text(p.unit)}] (default {p.default!r})"
               for i, p in enumerate(mechanism.spec.parameters)]
    length_doc = (f"   parakin.kinematics.conditioning's default length L is geometry[{_length_index(mechanism)}]"
                  f" = {_c_text(mechanism.spec.length)}.\n"
                  "   The kernel works on blocks of 8 poses in lockstep: one pose costs about as much as 8\n"
                  "   (measured: ~3 us at -O3 -march=native, 8-10 us at -O2; 0.4 us per pose in batches).")
    guard = f"PARAKIN_{name.upper()}_H"
    return "\n".join([
        f"/* parakin_{name}.h: {_c_text(mechanism.spec.title)} -- a standalone C99 library written by",
        f"   `parakin export-c --mechanism {_c_text(name)}` from the generated evaluators (do not edit).",
        "",
        "   No allocation, no globals, reentrant: every function reads only its arguments and writes",
        "   only its out_ arrays.  SI units (m, rad, s, kg, N).  Arrays are row major; batch",
        "   functions take n samples, sample major (element [i][j] of double[n][6] is x[6 * i + j]);",
        "   the shared inputs (geometry, inertia, gravity) are one vector for the whole batch.",
        f"   Pose coordinates g ({ng}): " + _c_text(", ".join(coords)) + f"; actuators q ({f}).",
        "   The geometry vector:",
        *geo_doc,
        *limits_doc,
        "",
        "   " + STATUS_DOC.replace("\n", "\n   ") + " */",
        f"#ifndef {guard}", f"#define {guard}", "",
        f"#define PARAKIN_{name.upper()}_NG {ng}  /* pose coordinates */",
        f"#define PARAKIN_{name.upper()}_F {f}  /* actuators */",
        f"#define PARAKIN_{name.upper()}_NGEOMETRY {len(geo_doc)}",
        f"#define PARAKIN_{name.upper()}_NLIMITS {len(limits_values)}  /* doubles in the limits vector */",
        *_defaults(mechanism, name, limits_values),
        "#define PARAKIN_OK 0",
        "#define PARAKIN_NO_CONVERGENCE 1", "",
        "/* --- batch functions (n samples) --- */",
        f'#include "{name}_kernels.h"', "",
        "/* --- forward kinematics and forward motion (Newton; see the comments in "
        f"{name}_forward.c) --- */",
        forward_prototypes(prefix, f, ng),
        f"/* --- the condition number of the unit-scaled J ({name}_condition.c) --- */",
        "/*" + length_doc[2:] + " */",
        condition_proto, "",
        _continuous(mechanism, prefix)[0],
        "/* --- single-sample functions --- */",
        *protos,
        "#endif", ""])


def _continuous(mechanism, prefix) -> tuple[str, str]:
    """(prototype, definition) of ``<prefix>forward_kinematics_continuous_1``: forward kinematics
    warm-started from g0 returning the pose in g0's chart (:mod:`parakin.kinematics.continuity`:
    the description's flip where g0 is flipped, then each periodic coordinate by the 2 pi k
    nearest g0); the flip's expressions printed by SymPy's C printer."""
    import sympy  # (export-c's header needs parakin.derive, hence SymPy, already)

    names = list(mechanism.coordinates)
    pose = mechanism.spec.pose
    sym = {n: sympy.Symbol(f"g[{i}]") for i, n in enumerate(names)}
    body = []
    if pose.nonnegative is not None and pose.flip:
        k = names.index(pose.nonnegative)
        pi_c = "3.14159265358979323846"  # (M_PI is not C99)
        flips = [f"        t[{names.index(n)}] = "
                 f"{sympy.ccode(e.evaluate(sym, backend_of(*sym.values()))).replace('M_PI', pi_c)};"
                 for n, e in pose.flip]
        body += [f"    if ((g0[{k}] < 0.0) != (out_g[{k}] < 0.0)) {{",
                 f"        double t[{len(names)}], g[{len(names)}];",
                 f"        for (int i = 0; i < {len(names)}; ++i) t[i] = g[i] = out_g[i];",
                 *flips,
                 f"        for (int i = 0; i < {len(names)}; ++i) out_g[i] = t[i];",
                 "    }"]
    for n in pose.periodic:
        i = names.index(n)
        body += [f"    {{ double r = fmod(3.14159265358979323846 - (out_g[{i}] - g0[{i}]), 6.28318530717958647692);",
                 "      if (r < 0.0) r += 6.28318530717958647692;",
                 f"      out_g[{i}] = g0[{i}] + (3.14159265358979323846 - r); }}"]
    head = (f"int {prefix}forward_kinematics_continuous_1(const double *restrict q, const double *restrict g0, "
            "const double *restrict geometry, double tol, long max_iterations, double *restrict out_g, "
            "double *restrict out_residual)")
    proto = ("/* Forward kinematics warm-started from g0 (the last cycle's pose), the pose returned in the\n"
             "   chart of g0 instead of the canonical one: a periodic coordinate by the 2 pi k nearest g0 (a\n"
             "   set point running 0 to 2 pi is not off by 2 pi), the flipped chart where g0 is in it.\n"
             "   Arguments and status as forward_kinematics_1. */\n" + head + ";\n")
    # (g is the pose the flip expressions read: declared where they are used)
    code = "\n".join([head, "{", f"    const int status = {prefix}forward_kinematics_1(q, g0, geometry, tol, "
                       "max_iterations, out_g, out_residual);", "    if (status != PARAKIN_OK) return status;",
                       *body, "    return status;", "}", ""])
    return proto, code


def _initializer(values) -> str:
    """A C initializer list of doubles that reads back exactly (repr is the shortest round trip)."""
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def _defaults(mechanism, name, limits_values) -> list[str]:
    """The header's named default values, as initializer macros (no globals: the library keeps
    none), e.g. ``const double geometry[PARAKIN_PRS3_NGEOMETRY] = PARAKIN_PRS3_DEFAULT_GEOMETRY;``:
    the geometry, the home pose, the limits vector, the bodies' inertial parameters and gravity
    of the description."""
    up = name.upper()
    geo = [float(p.default) for p in mechanism.spec.parameters]
    lines = ["/* The description's values, as initializers: e.g.",
             f"     const double geometry[PARAKIN_{up}_NGEOMETRY] = PARAKIN_{up}_DEFAULT_GEOMETRY; */",
             f"#define PARAKIN_{up}_DEFAULT_GEOMETRY {_initializer(geo)}",
             f"#define PARAKIN_{up}_HOME_POSE {_initializer(mechanism.home_pose)}  /* g at home */"]
    if limits_values:
        lines.append(f"#define PARAKIN_{up}_DEFAULT_LIMITS {_initializer(limits_values)}")
    if mechanism.spec.bodies:
        pi = mechanism.inertial_parameters()
        order = ", ".join(_c_text(b) for b in mechanism.body_names)
        lines += ["/* inertial parameters, 10 per body (m, m c_x, m c_y, m c_z, Ixx, Ixy, Ixz, Iyy, Iyz, Izz about",
                  f"   the body origin on body axes [kg, kg m, kg m^2]) in the order: {order} */",
                  f"#define PARAKIN_{up}_NINERTIA {len(pi)}",
                  f"#define PARAKIN_{up}_DEFAULT_INERTIA {_initializer(pi)}",
                  f"#define PARAKIN_{up}_DEFAULT_GRAVITY {_initializer(mechanism.spec.gravity)}  /* [m/s^2] */"]
    return lines + [""]


def _translation_unit(name, defs, continuous=()) -> str:
    """``parakin_<name>.c``: the generated files, the single-sample wrappers and the
    warm-started forward kinematics in one unit."""
    return "\n".join([
        f"/* parakin_{name}.c: the library in one translation unit (written by parakin export-c). */",
        f'#include "parakin_{name}.h"',
        f'#include "{name}_kernels.c"',
        f'#include "{name}_forward.c"',
        f'#include "{name}_condition.c"', "",
        *defs, *continuous])


def _example(mechanism, name, prefix, sigs, limits_values) -> str:
    """``main.c``: inverse kinematics, forward kinematics back, the joint limits and the condition number."""
    f = _f(sigs)
    ng = len(mechanism.coordinates)
    n_geo = len(mechanism.spec.parameters)
    g_home = ", ".join(repr(x) for x in mechanism.home_pose)
    geo = ", ".join(repr(float(p.default)) for p in mechanism.spec.parameters)
    return f"""\
/* Example: inverse kinematics of a pose near home, forward kinematics back from the
   actuator positions, the joint-limit check and the condition number at the pose. */
#include <stdio.h>
#include "parakin_{name}.h"

int main(void)
{{
    const double geometry[{n_geo}] = {{{geo}}};
    const double g_home[{ng}] = {{{g_home}}};
    double g[{ng}], q[{f}], g_fk[{ng}], residual;
    for (int k = 0; k < {ng}; ++k) g[k] = g_home[k] + 0.01 * (k + 1);
{_example_ik(prefix, sigs, f)}
    const int status = {prefix}forward_kinematics_1(q, g_home, geometry, {FORWARD_TOL!r}, {FORWARD_MAX_ITERATIONS}, g_fk, &residual);
    printf("status %d, residual %.3g\\n", status, residual);
    for (int k = 0; k < {ng}; ++k) printf("g[%d] = %.15g (forward kinematics: %.15g)\\n", k, g[k], g_fk[k]);
{_example_limits(prefix, limits_values)}    double cond;
    unsigned char cond_status;
    {prefix}condition(1, g, geometry, geometry[{_length_index(mechanism)}], &cond, &cond_status);
    printf("condition number %.6g (status %d)\\n", cond, (int)cond_status);
    return status == PARAKIN_OK ? 0 : 1;
}}
"""


def _makefile(name) -> str:
    """The ``Makefile``: ``make`` builds ``libparakin_<name>.a`` and the example."""
    return f"""\
# Builds libparakin_{name}.a and the example (written by parakin export-c).
# Portable defaults.  On the controller's own CPU, vector instructions make the single-pose
# forward kinematics (Newton on 8 lanes in lockstep) and the condition number about 3x faster:
#   make CFLAGS="-std=gnu99 -O3 -march=native -fno-math-errno -Wall -Wextra -Werror"
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Werror
LIB = libparakin_{name}.a

all: $(LIB) example

$(LIB): parakin_{name}.c parakin_{name}.h {name}_kernels.c {name}_kernels.h {name}_forward.c {name}_condition.c
\t$(CC) $(CFLAGS) -c parakin_{name}.c -o parakin_{name}.o
\tar rcs $@ parakin_{name}.o

example: main.c $(LIB)
\t$(CC) $(CFLAGS) main.c $(LIB) -lm -o $@

clean:
\trm -f parakin_{name}.o $(LIB) example

.PHONY: all clean
"""


def _limits_doc(mechanism, sigs) -> tuple[list[str], list[float]]:
    """The header's lines on the limits vector of ``limit_check`` / ``joint_limits``, and its values."""
    names = limit_names(mechanism.spec)
    if not names or "limit_check" not in sigs:
        return ["   No joint limits are declared (no limit_check function)."], []
    values = default_limits(mechanism.spec)
    lines = ["   The joint-limits vector (limit_check, joint_limits), min and max per limit, here with",
             "   the description's values (a controller may pass its own):"]
    for k, ((limb, joint, kind), (lo, hi)) in enumerate(zip(names, values, strict=True)):
        unit = _stroke_unit(mechanism.spec, limb) if kind == "stroke" else "rad"
        lines.append(f"    limits[{2 * k}], limits[{2 * k + 1}] = {_c_text(limb)} {_c_text(joint)} ({kind}): "
                     f"{float(lo)!r}, {float(hi)!r} [{unit}]")
    return lines, [float(x) for x in np.asarray(values, dtype=float).reshape(-1)]


def _condition_prototype(text: str, prefix: str) -> str:
    """The condition kernel's comment and prototype, as the generated file states them."""
    m = re.search(r"/\* Condition number of the unit-scaled generalized Jacobian.*?\*/\n"
                  + re.escape(f"long {prefix}condition(") + r"[^)]*\)", text, re.S)
    if m is None:
        raise GeneratedArtifactError(f"{prefix}condition: no documented prototype in the generated condition file")
    return m.group(0).replace("parakin/kinematics/conditioning.py, the NumPy reference", "parakin.kinematics.conditioning") + ";"


def _example_limits(prefix, values) -> str:
    if not values:
        return ""
    return (f"    const double limits[{len(values)}] = {{{', '.join(repr(v) for v in values)}}};\n"
            "    double margin;\n"
            f"    {prefix}limit_check_1(g, limits, geometry, &margin);\n"
            '    printf("inside the joint limits: %s\\n", margin >= 0.0 ? "yes" : "no");  /* only its sign is meant */\n')


def _example_ik(prefix, sigs, f) -> str:
    outs = sigs["inverse_kinematics"]["outputs"]
    decl = [f"    double ik_{p}[{_size(s)}];" for p, s in outs if p != "q"]
    call = ", ".join(["g", "geometry"] + ["q" if p == "q" else f"ik_{p}" for p, _ in outs])
    return "\n".join(decl + [f"    {prefix}inverse_kinematics_1({call});"])
