"""parakin benchmarks: throughput, op counts, memory and regeneration time.

``make bench`` (or ``python benchmarks/run.py [--quick]``) prints tables and
never asserts: timings on a shared machine are noisy, so targets are read
off the printed figures, not tested.

* Throughput of ``prs3.inverse_velocity`` and ``prs3.inverse_acceleration``
  (the public API, input validation and singularity checks included) for each
  backend, at N = 1e3, 1e5, 1e6 and 1e7 (streamed through the API in chunks
  of 1e6 into a preallocated output).  Median of >= 5 runs after a warm-up.
* In the same run, the obvious alternative as a baseline: CasADi forward-mode
  AD (``jtimes``) of the closed-form inverse kinematics, evaluated by CasADi's
  VM (``Function.map``) and by CasADi's own generated C, called in a C loop
  over the samples (compiled with the same flags as parakin's kernels).
* ``prs3.inverse_dynamics`` on backend 'c' at N = 1e6 (the API, validation and
  accuracy screen included, and the generated kernel alone through
  ``_evaluators.evaluate``), CPU and wall time, and in the same run the same
  computation through Pinocchio (benchmarks/pinocchio_prs3.py: RNEA, the loop
  closures' Jacobians and the solve for actuator and constraint forces), with
  the ratios; op counts of inverse_dynamics against inverse_acceleration's.
* Throughput against threads (1, 2) of ``prs3.inverse_acceleration`` on backend 'c'
  at N = 1e5, 1e6, 1e7 (wall, CPU, speed-up), the API against the raw kernel at
  1e6, and the crossover batch size: ``benchmarks/threads_bench.py``.
* Per-call latency of the ordinary API and of bound evaluators at N = 1, 10, 100,
  forward kinematics and forward motion (bound single pose, API at N = 1, C throughput at N = 1e5 from
  ``benchmarks/forward_c_bench.py``), first-compile time and Pinocchio's per-call
  anchor, each figure with its ratio to the anchor: ``benchmarks/latency.py``.
* The equations of motion and the closed-loop simulation: a bound forward_dynamics call,
  an RK4 step, the Sprint Z3 cycle under computed torque: ``benchmarks/control_bench.py``.
* Operation counts after CSE of the generated evaluators and of the baseline
  (CasADi instructions, excluding inputs, outputs and constants, after
  ``casadi.cse``), peak memory of the 1e7 runs, wall time of ``make regenerate`` and
  wall and CPU time of each mechanism's derivation (benchmarks/derivation_times.py).
* The MuJoCo export, MuJoCo's inverse dynamics and simulation of it against parakin's, and
  an animation frame: ``benchmarks/mjcf_bench.py``.

Single thread: OMP/OPENBLAS/MKL/NUMEXPR_NUM_THREADS are set to 1 before NumPy
is imported, CasADi maps are 'serial' and parakin's kernels run with
PARAKIN_NUM_THREADS=1 (except in threads_bench.py, which sets ``threads``).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
             "PARAKIN_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import ctypes  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from parakin import prs3  # noqa: E402
from parakin.runtime import artifacts, c_build  # noqa: E402
from parakin.runtime import evaluators as ev  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))  # pinocchio_prs3, _timing beside this file
from _timing import median_wall_cpu  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GEO = prs3.SPRINT_Z3
FUNCS = ("inverse_velocity", "inverse_acceleration")
CHUNK = 1_000_000


def samples(n, seed=0):
    rng = np.random.default_rng(seed)
    g = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 0.7, n), rng.uniform(0.55, 0.7, n)])
    return g, rng.uniform(-1, 1, (n, 3)), rng.uniform(-5, 5, (n, 3))


# --- the AD baseline -----------------------------------------------------------
def baseline_functions():
    """q_dot, q_ddot by CasADi AD (jtimes) of the closed-form IK q(g), after casadi.cse."""
    ik = artifacts.casadi_function("prs3", "inverse_kinematics")
    g, gd, gdd, geo = (ca.SX.sym(n, 3) for n in ("g", "g_dot", "g_ddot", "geometry"))
    q = ik(g, geo)[0]
    qd = ca.cse(ca.jtimes(q, g, gd))
    qdd = ca.cse(ca.jtimes(ca.jtimes(q, g, gd), g, gd) + ca.jtimes(q, g, gdd))
    return {
        "inverse_velocity": ca.Function("ad_inverse_velocity", [g, gd, geo], [qd]),
        "inverse_acceleration": ca.Function("ad_inverse_acceleration", [g, gd, gdd, geo], [qdd]),
    }


def op_count(f: ca.Function) -> int:
    """Operations of an SXFunction: instructions that are not input, output or constant."""
    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST}
    return sum(1 for k in range(f.n_instructions()) if f.instruction_id(k) not in skip)


def ours_as_casadi(name: str, outputs=None) -> ca.Function:
    """Our generated Function restricted to its main output (or the named ``outputs``), after casadi.cse."""
    f = artifacts.casadi_function("prs3", name)
    args = [ca.SX.sym(n, f.size1_in(k)) for k, n in enumerate(f.name_in())]
    res = f(*args)
    picked = [res[0]] if outputs is None else [res[f.name_out().index(o)] for o in outputs]
    return ca.Function(f"ours_{name}", args, [ca.cse(ca.vertcat(*picked))])


LOOP_C = """
#include <stddef.h>
void loop_{name}(long n, const double *g, const double *g_dot, const double *g_ddot,
                 const double *geometry, double *out)
{{
    casadi_int iw[{iw} + 1];
    casadi_real w[{w} + 1];
    for (long i = 0; i < n; ++i) {{
        const casadi_real *arg[4] = {{g + 3 * i, g_dot + 3 * i, {third}, geometry}};
        casadi_real *res[1] = {{out + 3 * i}};
        ad_{name}(arg, res, iw, w, 0);
    }}
}}
"""


def baseline_c_library(funcs: dict, tmp: Path):
    cg = ca.CodeGenerator("baseline.c", {"with_header": False})
    for f in funcs.values():
        cg.add(f)
    cg.generate(str(tmp) + "/")
    src = (tmp / "baseline.c").read_text()
    for name, f in funcs.items():
        third = "g_ddot + 3 * i" if name == "inverse_acceleration" else "geometry"
        src += LOOP_C.format(name=name, iw=f.sz_iw(), w=f.sz_w(), third=third)
    (tmp / "baseline.c").write_text(src)
    lib = tmp / "baseline.so"
    subprocess.run([c_build.find_compiler(), *c_build.C_FLAGS, str(tmp / "baseline.c"), "-o", str(lib), "-lm"], check=True)
    return ctypes.CDLL(str(lib))


def call_baseline_c(lib, name, g, gd, gdd):
    fn = getattr(lib, f"loop_{name}")
    fn.restype = None
    fn.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * 5
    out = np.empty((g.shape[0], 3))
    geo = np.array(GEO.as_tuple())
    fn(g.shape[0], g.ctypes.data, gd.ctypes.data, gdd.ctypes.data, geo.ctypes.data, out.ctypes.data)
    return out


def call_baseline_vm(funcs, name, g, gd, gdd):
    out = np.empty((g.shape[0], 3))
    for s in range(0, g.shape[0], 65536):
        e = min(g.shape[0], s + 65536)
        F = funcs[name].map(e - s, "serial")
        args = [ca.DM(g[s:e].T), ca.DM(gd[s:e].T)] + ([ca.DM(gdd[s:e].T)] if name == "inverse_acceleration" else [])
        out[s:e] = np.asarray(F(*args, ca.DM(list(GEO.as_tuple()))).full()).T
    return out


def call_ours(backend, name, g, gd, gdd):
    fn = getattr(prs3, name)
    args = (g, gd, gdd) if name == "inverse_acceleration" else (g, gd)
    n = g.shape[0]
    if n <= CHUNK:
        return fn(*args, backend=backend)
    out = np.empty((n, 3))
    for s in range(0, n, CHUNK):  # streamed: bounded temporaries
        out[s:s + CHUNK] = fn(*(a[s:s + CHUNK] for a in args), backend=backend)
    return out


def timed(call, repeats):
    call()  # warm-up (compiles, caches maps)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        call()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


# --- inverse dynamics against Pinocchio -------------------------------------------
def dynamics_section(n, n_pin, repeats):
    """prs3.inverse_dynamics on backend 'c' (API and kernel) against Pinocchio; op counts."""
    print("inverse_dynamics (3-PRS, Sprint Z3 inertia, gravity, no external wrench), one thread")
    g, gd, gdd = samples(n, seed=1)
    ref = prs3.inverse_dynamics(g[:5000], gd[:5000], gdd[:5000], backend="numpy").force
    err = np.max(np.abs(prs3.inverse_dynamics(g[:5000], gd[:5000], gdd[:5000], backend="c").force - ref))
    assert err < 1e-10 * np.max(np.abs(ref)), err
    mech = prs3.mechanism()
    geo = np.array(GEO.as_tuple())
    inputs = {"g": g, "g_dot": gd, "g_ddot": gdd, "wrench_force": np.zeros((n, 3)),
              "wrench_moment": np.zeros((n, 3)), "inertia": mech.inertial_parameters(),
              "gravity": np.array(mech.spec.gravity)}
    rows = {
        f"parakin API, backend c (N = {n:.0e})": (n, median_wall_cpu(lambda: prs3.inverse_dynamics(g, gd, gdd, backend="c"), repeats)),
        f"parakin kernel alone, c (N = {n:.0e})": (n, median_wall_cpu(lambda: ev.evaluate("inverse_dynamics", inputs, geo, n, "c", "prs3"), repeats)),
    }
    try:
        import pinocchio_prs3  # benchmarks/ (needs the dev extra's `pin`)
    except ImportError as exc:
        pin_t = None
        print(f"  Pinocchio not available ({exc}): no peer figure")
    else:
        pin_t = pinocchio_prs3.time_inverse_dynamics(n_pin)
        rows[f"Pinocchio {pinocchio_prs3.pin.__version__}: RNEA + J_c + solve (N = {n_pin:.0e})"] = (
            n_pin, (pin_t.wall_s, pin_t.cpu_s))
        rows[f"Pinocchio end to end from (g, g_dot, g_ddot) (N = {n_pin:.0e})"] = (
            n_pin, (pin_t.end_to_end_wall_s, pin_t.end_to_end_cpu_s))
    print(f"  {'':58s} {'M/s (wall)':>11s} {'M/s (CPU)':>10s} {'wall [s]':>9s} {'CPU [s]':>8s}")
    rates = {}
    for label, (m, (wall, cpu)) in rows.items():
        rates[label] = (m / wall, m / cpu)
        print(f"  {label:58s} {m / wall / 1e6:11.3f} {m / cpu / 1e6:10.3f} {wall:9.3f} {cpu:8.3f}")
    if pin_t is not None:
        labels = list(rows)
        for ours in labels[:2]:
            for theirs in labels[2:]:
                w = rates[ours][0] / rates[theirs][0]
                c = rates[ours][1] / rates[theirs][1]
                print(f"  ratio {ours.split(' (')[0]:30s} / {theirs.split(' (')[0].split(':')[-1].strip():26s}"
                      f" {w:8.1f} x (wall) {c:8.1f} x (CPU)")
    o_dyn = op_count(ours_as_casadi("inverse_dynamics", outputs=("force", "constraint", "power")))
    o_force = op_count(ours_as_casadi("inverse_dynamics", outputs=("force",)))
    o_acc = op_count(ours_as_casadi("inverse_acceleration"))
    man = ev.manifest()["op_counts"]
    print(f"  op counts after CSE (CasADi instructions): inverse_dynamics {o_dyn} (force alone {o_force}; "
          f"sympy count_ops {man['inverse_dynamics']}) against inverse_acceleration {o_acc} "
          f"(sympy {man['inverse_acceleration']}): {o_dyn / o_acc:.2f} x")
    print()


# --- memory (fresh process per measurement) -----------------------------------
def _status_kib(field):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(field)


def memory_child(kind, name, n):
    """Peak RSS during one call, attributed to inputs, outputs and temporaries.

    Linux: the inputs are made resident first, the kernel's peak-RSS counter is
    reset (``/proc/self/clear_refs``), the call runs, and VmHWM is read back."""
    g, gd, gdd = (np.empty((n, 3)) for _ in range(3))
    for s in range(0, n, CHUNK):
        g[s:s + CHUNK], gd[s:s + CHUNK], gdd[s:s + CHUNK] = samples(min(CHUNK, n - s), seed=s)
    if name == "inverse_velocity":
        del gdd
        gdd = None
    in_bytes = g.nbytes + gd.nbytes + (gdd.nbytes if gdd is not None else 0)
    out_bytes = n * 3 * 8
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")  # reset VmHWM to the current RSS
    rss_before = _status_kib("VmRSS") * 1024
    out = call_ours(kind, name, g, gd, gdd)
    peak = _status_kib("VmHWM") * 1024
    # everything resident before the call except the inputs is interpreter and libraries
    attributable = peak - rss_before + in_bytes
    print(json.dumps({"peak": attributable, "inputs": in_bytes, "outputs": out_bytes,
                      "checksum": float(np.sum(out[::9973]))}))


def measure_memory(backend, name, n):
    proc = subprocess.run([sys.executable, __file__, "--memory-child", backend, name, str(n)],
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout)


# benchmarks/<script> run after the figures above, each taking --quick
QUICK_SCRIPTS = ("workspace_map.py", "latency.py", "mjcf_bench.py", "control_bench.py", "stiffness_bench.py",
                 "identification_bench.py", "design_bench.py",
                 "defaults_bench.py")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="N up to 1e6, 3 repeats (a smoke run)")
    parser.add_argument("--memory-child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        kind, name, n = args.memory_child
        memory_child(kind, name, int(n))
        return
    repeats = 3 if args.quick else 5
    sizes = [10**3, 10**5, 10**6] + ([] if args.quick else [10**7])
    print(__doc__.split("\n\n")[0])
    print(f"threads: 1 (OMP/OPENBLAS/MKL/NUMEXPR_NUM_THREADS=1, serial CasADi maps); median of {repeats} "
          f"runs after a warm-up; N = 1e7 streamed in chunks of {CHUNK:.0e}")
    print(f"machine: {os.cpu_count()} cores; numpy {np.__version__}, casadi {ca.__version__}; "
          f"C flags: {' '.join(c_build.C_FLAGS)}\n")

    funcs = baseline_functions()
    tmp = Path(tempfile.mkdtemp(prefix="parakin-bench-"))
    lib = baseline_c_library(funcs, tmp)
    ev.compile_c()  # our kernels: compiled once into the cache, outside the timings

    G, GD, GDD = samples(max(sizes))
    # correctness first: every runner gives the same numbers
    for name in FUNCS:
        g, gd, gdd = G[:5000], GD[:5000], GDD[:5000]
        ref = call_ours("numpy", name, g, gd, gdd)
        for label, f in (("c", lambda: call_ours("c", name, g, gd, gdd)),
                         ("casadi", lambda: call_ours("casadi", name, g, gd, gdd)),
                         ("AD VM", lambda: call_baseline_vm(funcs, name, g, gd, gdd)),
                         ("AD C", lambda: call_baseline_c(lib, name, g, gd, gdd))):
            err = np.max(np.abs(f() - ref)) / np.max(np.abs(ref))
            assert err < 1e-10, (name, label, err)
    print("all runners agree with the generated NumPy evaluator to < 1e-10 (relative)\n")

    runners = {
        "numpy (generated)": lambda name, g, gd, gdd: call_ours("numpy", name, g, gd, gdd),
        "casadi map (generated)": lambda name, g, gd, gdd: call_ours("casadi", name, g, gd, gdd),
        "c (generated)": lambda name, g, gd, gdd: call_ours("c", name, g, gd, gdd),
        "baseline AD, casadi VM": lambda name, g, gd, gdd: call_baseline_vm(funcs, name, g, gd, gdd),
        "baseline AD, casadi C": lambda name, g, gd, gdd: call_baseline_c(lib, name, g, gd, gdd),
    }
    results = {}
    for name in FUNCS:
        print(f"{name}: samples per second [M/s]")
        print(f"  {'':26s}" + "".join(f"{f'N={n:.0e}':>11s}" for n in sizes))
        for label, run in runners.items():
            row = []
            for n in sizes:
                if "VM" in label or "casadi map" in label:
                    reps = repeats if n <= 10**6 else 1 if args.quick else 5
                else:
                    reps = repeats
                t = timed(lambda: run(name, G[:n], GD[:n], GDD[:n]), reps)
                row.append(n / t / 1e6)
                results[(name, label, n)] = n / t
            print(f"  {label:26s}" + "".join(f"{x:11.2f}" for x in row))
        for ours in ("numpy (generated)", "c (generated)"):
            for base in ("baseline AD, casadi VM", "baseline AD, casadi C"):
                ratios = [results[(name, ours, n)] / results[(name, base, n)] for n in sizes]
                print(f"  ratio {ours.split()[0]:5s} / {base[12:]:10s}   " + "".join(f"{r:11.2f}" for r in ratios))
        print()

    print("operation counts after CSE (CasADi instructions without inputs, outputs, constants)")
    print(f"  {'evaluator':24s} {'ours':>8s} {'AD baseline':>12s} {'ratio':>7s} {'ours (sympy count_ops)':>24s}")
    man = ev.manifest()
    for name in FUNCS:
        o, b = op_count(ours_as_casadi(name)), op_count(funcs[name])
        print(f"  {name:24s} {o:8d} {b:12d} {o / b:7.2f} {man['op_counts'][name]:24d}")
    print()

    dynamics_section(10**6, 10**5 if args.quick else 10**6, repeats)
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "threads_bench.py")] + (["--quick"] if args.quick else []),
                   check=True)
    print()

    if not args.quick:
        n = 10**7
        print("peak memory of the N = 1e7 runs (fresh process each; peak RSS during the call, minus the "
              "interpreter's own)")
        for name in FUNCS:
            for backend in ("numpy", "c", "casadi"):
                m = measure_memory(backend, name, n)
                io = m["inputs"] + m["outputs"]
                total = m["peak"]
                print(f"  {name:22s} {backend:7s} inputs {m['inputs'] / 2**20:6.0f} MiB, outputs "
                      f"{m['outputs'] / 2**20:5.0f} MiB, peak {total / 2**20:6.0f} MiB = {total / io:.2f} x (inputs + outputs)")
        print()

    t = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        subprocess.run([sys.executable, "-m", "parakin.derive", "--out", out, "--quiet"], check=True)
    print(f"make regenerate (python -m parakin.derive): {time.perf_counter() - t:.1f} s wall\n")
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "derivation_times.py")], check=True)  # per mechanism
    print()
    # the per-capability benchmarks, each a script of its own (its own process: its own peak memory)
    for script in QUICK_SCRIPTS:
        subprocess.run([sys.executable, str(ROOT / "benchmarks" / script)] + (["--quick"] if args.quick else []),
                       check=True)
        print()
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "control_cycle_c.py")], check=True)
    print()
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "retime_bench.py")], check=True)  # with the jerk limits


if __name__ == "__main__":
    main()
