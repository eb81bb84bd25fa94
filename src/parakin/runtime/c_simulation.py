"""The C source of the closed-loop simulation core (:mod:`parakin.control.c_core` calls it).

One C function runs what :func:`parakin.control.simulation.simulate` runs in Python
for the built-in computed-torque controller: per tick the plant's pose (Newton
warm-started, in the chart of its start), the measured state, the controller's
forces from the model's inertia, the saturation (the force limits, then the motors' torque
limits, rotor term included, by the pattern search of :func:`parakin.control.plant.saturate`
on the state's M and h: ``q_ddot = M^-1 (F - h)`` is affine in the forces), then the RK4 steps
with the forces held.  The plant's accelerations at every RK4 stage are ``M^-1 (force - h)`` from
the generated ``equations_of_motion`` (derive/motion_equations.py); the controller's
forces come from ``inverse_dynamics``.  Its only library is itself: the generated kernels
it calls (``forward_kinematics_limited``, ``actuator_jacobian``, ``inverse_dynamics``,
``inverse_acceleration``, ``equations_of_motion``) come in as function pointers from the
already compiled
forward library (which holds every kernel), so this source compiles in well under
a second.  The kernels' prototypes are written from MANIFEST.json's signatures,
and so are the checks of their diagnostic outputs: ``min_reach >= 0``,
``min_transmission`` and ``pivot_ratio`` above the singularity threshold.  Any
failure returns its tick and code; the caller then runs the Python loop, which
raises the ordinary error with its message.
"""

from __future__ import annotations

from parakin.runtime.artifacts import manifest, stem

__all__ = ["SIMULATION", "simulation_source", "KERNELS"]

SIMULATION = "simulation"  # the library name in c_build.c_library
KERNELS = ("actuator_jacobian", "inverse_dynamics", "inverse_acceleration", "equations_of_motion")
_POSITIVE = ("min_transmission", "pivot_ratio")  # > the singularity threshold
_NONNEGATIVE = ("min_reach",)  # >= 0: reachable


def _size(shape) -> int:
    n = 1
    for k in shape:
        n *= k
    return n


def _kernel(name: str, sig: dict, n: str, given: dict) -> tuple[str, str, str]:
    """(typedef, call, check) of kernel ``name`` on ``n`` samples: inputs and outputs by port from
    ``given`` (C expressions), the other outputs into scratch arrays, the diagnostics checked."""
    nin, nout = len(sig["inputs"]), len(sig["outputs"])
    typedef = (f"typedef void (*{name}_t)(long" + ", const double *" * nin + ", double *" * nout + ");")
    args, scratch, checks = [n], [], []
    for port, _ in sig["inputs"]:
        args.append(given[port])
    for port, shape in sig["outputs"]:
        if port in given:
            args.append(given[port])
            continue
        buf = f"s_{port}"
        scratch.append(f"double {buf}[(N + 1) * {_size(shape)}];")
        args.append(buf)
        if port in _NONNEGATIVE:
            checks.append(f"for (long i = 0; i < {n}; ++i) if (!({buf}[i] >= 0.0)) return 3;")
        elif port in _POSITIVE:
            checks.append(f"for (long i = 0; i < {n}; ++i) if (!({buf}[i] > c->sing)) return 4;")
    body = "{ " + " ".join(scratch) + f" c->{name}({', '.join(args)}); " + " ".join(checks) + " }"
    return typedef, body, ""


_PRELUDE = r"""
#include <math.h>
#include <string.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef long (*fk_t)(long, const double *, const double *, const double *, const double *, double, long,
                     double *, double *, int *);
%(typedefs)s

struct ctx {
    fk_t fk; actuator_jacobian_t actuator_jacobian; inverse_dynamics_t inverse_dynamics;
    inverse_acceleration_t inverse_acceleration; equations_of_motion_t equations_of_motion;
    const double *geometry, *limits, *gravity, *periodic;
    double tol, sing; long maxit, nonneg;
};

/* A x = b in place, Gaussian elimination with partial pivoting; 5 where A is singular. */
static int solve(double A[N][N], double b[N])
{
    for (int k = 0; k < N; ++k) {
        int p = k;
        for (int i = k + 1; i < N; ++i) if (fabs(A[i][k]) > fabs(A[p][k])) p = i;
        if (!(fabs(A[p][k]) > 0.0)) return 5;
        if (p != k) {
            for (int j = 0; j < N; ++j) { const double t = A[k][j]; A[k][j] = A[p][j]; A[p][j] = t; }
            const double t = b[k]; b[k] = b[p]; b[p] = t;
        }
        for (int i = k + 1; i < N; ++i) {
            const double m = A[i][k] / A[k][k];
            for (int j = k; j < N; ++j) A[i][j] -= m * A[k][j];
            b[i] -= m * b[k];
        }
    }
    for (int k = N - 1; k >= 0; --k) {
        double s = b[k];
        for (int j = k + 1; j < N; ++j) s -= A[k][j] * b[j];
        b[k] = s / A[k][k];
    }
    return 0;
}

/* The pose of q by Newton from g (in: the warm start, out: the pose in its chart); 1: no
   convergence or beyond a limit, 2: the start is in the flipped chart (the caller's Python). */
static int pose(const struct ctx *c, const double *q, double *g)
{
    double out[N], res;
    int status = 0;
    c->fk(1, q, g, c->geometry, c->limits, c->tol, c->maxit, out, &res, &status);
    if (status != 0) return 1;
    if (c->nonneg >= 0 && ((g[c->nonneg] < 0.0) != (out[c->nonneg] < 0.0))) return 2;
    for (int i = 0; i < N; ++i) {
        if (c->periodic[i] != 0.0) {  /* the 2 pi k nearest the start, as Python's (pi - x) %% 2 pi */
            double r = fmod(M_PI - (out[i] - g[i]), 2.0 * M_PI);
            if (r < 0.0) r += 2.0 * M_PI;
            out[i] = g[i] + (M_PI - r);
        }
    }
    memcpy(g, out, sizeof out);
    return 0;
}

/* g_dot = J_q^-1 q_dot at g */
static int rates(const struct ctx *c, const double *g, const double *q_dot, double J[N][N], double *g_dot)
{
    %(aj)s
    for (int i = 0; i < N; ++i) g_dot[i] = q_dot[i];
    double A[N][N];
    memcpy(A, J, sizeof A);
    return solve(A, g_dot);
}

/* the plant: q_ddot (and g, g_dot; g_ddot where asked) at (q, q_dot) under force tau, from the
   generated equations of motion force = M q_ddot + h (derive/motion_equations.py) */
static int accelerations(const struct ctx *c, const double *inertia, const double *q, const double *q_dot,
                         const double *tau, double *g, double *g_dot, double *q_ddot, double *g_ddot_out,
                         double *mh)
{
    int e = pose(c, q, g);
    if (e) return e;
    double J[N][N];
    if ((e = rates(c, g, q_dot, J, g_dot))) return e;
    double M[N][N], h[N], w[3] = {0.0, 0.0, 0.0};
    %(eom)s
    if (mh) { memcpy(mh, M, sizeof M); memcpy(mh + N * N, h, sizeof h); }  /* (M, h) for the motors' saturation */
    for (int i = 0; i < N; ++i) q_ddot[i] = tau[i] - h[i];
    if ((e = solve(M, q_ddot))) return e;
    if (g_ddot_out) {  /* g_ddot = J_q^-1 (q_ddot - b), b = J_q_dot g_dot: q_a_ddot at g_ddot = 0 */
        double zero[N], b[N];
        memset(zero, 0, sizeof zero);
        { const double *g_ddot = zero; double *q_ddot = b; %(ia)s }
        for (int i = 0; i < N; ++i) g_ddot_out[i] = q_ddot[i] - b[i];
        if ((e = solve(J, g_ddot_out))) return e;
    }
    return 0;
}

/* the model: the forces that give q_ddot = v at (q, q_dot) */
static int forces(const struct ctx *c, const double *inertia, const double *q, const double *q_dot,
                  const double *v, double *g, double *tau)
{
    int e = pose(c, q, g);
    if (e) return e;
    double J[N][N], g_dot[N], zero[N], b[N], w[3] = {0.0, 0.0, 0.0};
    if ((e = rates(c, g, q_dot, J, g_dot))) return e;
    memset(zero, 0, sizeof zero);
    { const double *g_ddot = zero; double *q_ddot = b; %(ia)s }
    double g_ddot[N];
    for (int i = 0; i < N; ++i) g_ddot[i] = v[i] - b[i];
    if ((e = solve(J, g_ddot))) return e;
    %(id1)s
    return 0;
}

static int rk4(const struct ctx *c, const double *inertia, double *q, double *qd, const double *tau, double dt,
               double *g, const double *a1)
{
    double gd[N], a2[N], a3[N], a4[N], x[N], v2[N], v3[N], v4[N];
    int e;
    for (int i = 0; i < N; ++i) { v2[i] = qd[i] + 0.5 * dt * a1[i]; x[i] = q[i] + 0.5 * dt * qd[i]; }
    if ((e = accelerations(c, inertia, x, v2, tau, g, gd, a2, 0, 0))) return e;
    for (int i = 0; i < N; ++i) { v3[i] = qd[i] + 0.5 * dt * a2[i]; x[i] = q[i] + 0.5 * dt * v2[i]; }
    if ((e = accelerations(c, inertia, x, v3, tau, g, gd, a3, 0, 0))) return e;
    for (int i = 0; i < N; ++i) { v4[i] = qd[i] + dt * a3[i]; x[i] = q[i] + dt * v3[i]; }
    if ((e = accelerations(c, inertia, x, v4, tau, g, gd, a4, 0, 0))) return e;
    for (int i = 0; i < N; ++i) {
        q[i] += dt / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        qd[i] += dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
    }
    return 0;
}

static void context(struct ctx *cx, const void *const *fns, const double *geometry, const double *limits,
                    const double *gravity, const double *periodic, long nonneg, const double *params)
{
    memcpy(&cx->fk, &fns[0], sizeof cx->fk);
    memcpy(&cx->actuator_jacobian, &fns[1], sizeof cx->actuator_jacobian);
    memcpy(&cx->inverse_dynamics, &fns[2], sizeof cx->inverse_dynamics);
    memcpy(&cx->inverse_acceleration, &fns[3], sizeof cx->inverse_acceleration);
    memcpy(&cx->equations_of_motion, &fns[4], sizeof cx->equations_of_motion);
    cx->geometry = geometry; cx->limits = limits; cx->gravity = gravity; cx->periodic = periodic;
    cx->nonneg = nonneg; cx->tol = params[3]; cx->maxit = (long)params[4]; cx->sing = params[5];
}

/* The motors' torque limits (parakin.control.plant.saturate, its module docstring derives it).
   m: k [m/rad or 1], eta, J_rotor / k, the torque limit [N m], N of each.  The motor torque of
   force F at rate qd and acceleration a: J_rotor a / k + (k F / eta motoring or at rest, eta k F
   generating). */
#define REL 1e-12  /* a torque within this fraction of its limit is at it (the linear solve's round-off) */
static double branch(const double *m, int i, double F, double qd)
{
    return F * qd >= 0.0 ? m[i] / m[N + i] : m[N + i] * m[i];
}

static double motor_torque(const double *m, int i, double F, double qd, double a)
{
    return m[2 * N + i] * a + branch(m, i, F, qd) * F;
}

/* The forces F with the motors of sg (+-1) at +-their limits and the others at u, through the
   accelerations a0 + A F; 1 if consistent (free motors within, saturated ones short of their
   command towards the limit), 0 if not, -5 where the linear equations are singular. */
static int pattern(const double *m, double A[N][N], const double *a0, const double *qd, const double *u,
                   const int *sg, double *F)
{
    double coef[N];
    int same = 0;
    memcpy(F, u, N * sizeof(double));
    for (int it = 0; it < 3 && !same; ++it) {  /* the transmission's branch of each saturated force */
        double S[N][N], b[N];
        for (int i = 0; i < N; ++i) {
            coef[i] = branch(m, i, F[i], qd[i]);
            for (int j = 0; j < N; ++j)
                S[i][j] = sg[i] ? m[2 * N + i] * A[i][j] + (i == j ? coef[i] : 0.0) : (i == j ? 1.0 : 0.0);
            b[i] = sg[i] ? sg[i] * m[3 * N + i] - m[2 * N + i] * a0[i] : u[i];
        }
        if (solve(S, b)) return -5;
        memcpy(F, b, sizeof b);
        same = 1;
        for (int i = 0; i < N; ++i) if (sg[i] && branch(m, i, F[i], qd[i]) != coef[i]) same = 0;
    }
    if (!same) return 0;
    for (int i = 0; i < N; ++i) {
        double a = a0[i];
        for (int j = 0; j < N; ++j) a += A[i][j] * F[j];
        const double tau = motor_torque(m, i, F[i], qd[i], a), scale = fabs(u[i]) > 1.0 ? fabs(u[i]) : 1.0;
        if (sg[i] ? !(sg[i] * (F[i] - u[i]) <= REL * scale) : !(fabs(tau) <= m[3 * N + i] * (1.0 + REL))) return 0;
    }
    return 1;
}

/* Saturate the forces F (in: commanded, out: applied) and their accelerations a = M^-1 (F - h)
   (mh: M then h at the state) by the motors' limits: the patterns fewest saturated first, each
   in itertools.product((0, 1, -1)) order as plant._patterns; the first consistent one.  sat: the
   motors at their limits.  0, 5 (a singular matrix), or 7 (no consistent pattern). */
static int motor_saturate(const double *m, const double *mh, const double *qd, double *F, double *a,
                          unsigned char *sat)
{
    int over = 0;
    for (int i = 0; i < N; ++i) {
        sat[i] = 0;
        if (fabs(motor_torque(m, i, F[i], qd[i], a[i])) > m[3 * N + i] * (1.0 + REL)) over = 1;
    }
    if (!over) return 0;
    double A[N][N], a0[N], u[N], Fp[N];
    for (int j = 0; j < N; ++j) {  /* A = M^-1 by columns, a0 = -M^-1 h: q_ddot = a0 + A F */
        double Mc[N][N], col[N];
        memcpy(Mc, mh, sizeof Mc);
        for (int i = 0; i < N; ++i) col[i] = i == j ? 1.0 : 0.0;
        if (solve(Mc, col)) return 5;
        for (int i = 0; i < N; ++i) A[i][j] = col[i];
    }
    for (int i = 0; i < N; ++i) {
        a0[i] = 0.0;
        for (int j = 0; j < N; ++j) a0[i] -= A[i][j] * mh[N * N + j];
    }
    memcpy(u, F, sizeof u);
    long total = 1;
    for (int i = 0; i < N; ++i) total *= 3;
    for (int count = 1; count <= N; ++count) {
        for (long p = 1; p < total; ++p) {
            int sg[N], nsat = 0;
            long r = p;
            for (int i = N - 1; i >= 0; --i, r /= 3) { sg[i] = (int)(r %% 3) == 2 ? -1 : (int)(r %% 3); nsat += sg[i] != 0; }
            if (nsat != count) continue;
            const int ok = pattern(m, A, a0, qd, u, sg, Fp);
            if (ok < 0) return 5;
            if (!ok) continue;
            double Mc[N][N];
            memcpy(Mc, mh, sizeof Mc);
            for (int i = 0; i < N; ++i) { F[i] = Fp[i]; a[i] = Fp[i] - mh[N * N + i]; sat[i] = sg[i] != 0; }
            return solve(Mc, a);
        }
    }
    return 7;
}

/* One state's forward dynamics (parakin.dynamics.bound_forward), its arguments in one struct
   (every member 8 bytes); g: in the warm start, out the pose.  Returns 0 or a failure code
   (6: an input not finite; 5 also for an output that is not). */
struct %(prefix)sfd_packed {
    const void *const *fns; const double *geometry, *limits, *gravity, *periodic; long nonneg;
    const double *params, *inertia, *q, *q_dot, *force; double *g, *g_dot, *g_ddot, *q_ddot;
};
int %(prefix)sforward_dynamics_packed(const struct %(prefix)sfd_packed *a)
{
    struct ctx cx;
    for (int i = 0; i < N; ++i)  /* (NaN or inf in: the caller's Python path words the error) */
        if (!(isfinite(a->q[i]) && isfinite(a->q_dot[i]) && isfinite(a->force[i]))) return 6;
    context(&cx, a->fns, a->geometry, a->limits, a->gravity, a->periodic, a->nonneg, a->params);
    int e = accelerations(&cx, a->inertia, a->q, a->q_dot, a->force, a->g, a->g_dot, a->q_ddot, a->g_ddot, 0);
    for (int i = 0; i < N && !e; ++i) if (!isfinite(a->q_ddot[i]) || !isfinite(a->g_ddot[i])) e = 5;
    return e;
}

/* The simulation (parakin.control.c_core documents the arguments).  Returns -1, or the tick
   of a failure with its code in *code (1 Newton or a limit, 2 a flipped chart, 3 unreachable,
   4 near a singularity, 5 a singular matrix, 7 no forces within the motors' limits). */
long %(prefix)ssimulate(const void *const *fns, const double *geometry, const double *limits, const double *gravity,
                       const double *periodic, long nonneg, const double *params, const double *inertia_plant,
                       const double *inertia_model, long n, long sub, const double *q_ref, const double *qd_ref,
                       const double *qdd_ref, const double *noise_q, const double *noise_qd, const double *limit,
                       const double *motor, const double *g_start, double *out_q, double *out_qd, double *out_qdd, double *out_g,
                       double *out_gd, double *out_cmd, double *out_force, unsigned char *out_sat, int *code)
{
    struct ctx cx;
    context(&cx, fns, geometry, limits, gravity, periodic, nonneg, params);
    const double Kp = params[0], Kd = params[1], dt = params[2];
    const struct ctx *c = &cx;
    double q[N], qd[N], g[N], gm[N], J[N][N];
    memcpy(q, q_ref, sizeof q); memcpy(qd, qd_ref, sizeof qd);
    memcpy(g, g_start, sizeof g); memcpy(gm, g_start, sizeof gm);
    for (long k = 0; k < n; ++k) {
        double gd[N], qm[N], qdm[N], v[N], u[N], f[N], a1[N];
        int e = pose(c, q, g);
        if (!e) e = rates(c, g, qd, J, gd);
        for (int i = 0; i < N && !e; ++i) {
            qm[i] = q[i] + noise_q[k * N + i];
            qdm[i] = qd[i] + noise_qd[k * N + i];
            v[i] = qdd_ref[k * N + i] + Kd * (qd_ref[k * N + i] - qdm[i]) + Kp * (q_ref[k * N + i] - qm[i]);
        }
        if (!e) e = forces(c, inertia_model, qm, qdm, v, gm, u);
        for (int i = 0; i < N && !e; ++i) {
            if (!isfinite(u[i])) e = 5;
            f[i] = u[i] > limit[i] ? limit[i] : u[i] < -limit[i] ? -limit[i] : u[i];
            out_q[k * N + i] = q[i]; out_qd[k * N + i] = qd[i]; out_g[k * N + i] = g[i];
            out_gd[k * N + i] = gd[i]; out_cmd[k * N + i] = u[i];
        }
        double gs[N], mh[N * N + N];
        unsigned char by_motor[N];
        memset(by_motor, 0, sizeof by_motor);
        if (!e) e = accelerations(c, inertia_plant, q, qd, f, g, gs, a1, 0, mh);
        if (!e && motor) e = motor_saturate(motor, mh, qd, f, a1, by_motor);
        for (int i = 0; i < N && !e; ++i) {
            out_qdd[k * N + i] = a1[i]; out_force[k * N + i] = f[i];
            out_sat[k * N + i] = fabs(u[i]) > limit[i] || by_motor[i];
        }
        for (long s = 0; s < sub && k < n - 1 && !e; ++s) {
            if (s > 0) e = accelerations(c, inertia_plant, q, qd, f, g, gs, a1, 0, 0);
            if (!e) e = rk4(c, inertia_plant, q, qd, f, dt, g, a1);
        }
        if (e) { *code = e; return k; }
    }
    return -1;
}
"""


def simulation_source(mechanism: str) -> str:
    """The C source of the simulation core of ``mechanism`` (its f == n_g actuators)."""
    sigs = manifest(mechanism)["signatures"]
    prefix = f"parakin_{stem(mechanism)}_"
    f = dict(sigs["inverse_kinematics"]["outputs"])["q"][0]
    aj = _kernel("actuator_jacobian", sigs["actuator_jacobian"], "1", {"g": "g", "geometry": "c->geometry",
                                                                        "J_q": "&J[0][0]"})
    eom = _kernel("equations_of_motion", sigs["equations_of_motion"], "1", {
        "g": "g", "g_dot": "g_dot", "wrench_force": "w", "wrench_moment": "w", "inertia": "inertia",
        "gravity": "c->gravity", "geometry": "c->geometry", "M": "&M[0][0]", "h": "h"})
    id1 = _kernel("inverse_dynamics", sigs["inverse_dynamics"], "1", {
        "g": "g", "g_dot": "g_dot", "g_ddot": "g_ddot", "wrench_force": "w", "wrench_moment": "w",
        "inertia": "inertia", "gravity": "c->gravity", "geometry": "c->geometry", "force": "tau"})
    ia = _kernel("inverse_acceleration", sigs["inverse_acceleration"], "1", {
        "g": "g", "g_dot": "g_dot", "g_ddot": "g_ddot", "geometry": "c->geometry", "q_a_ddot": "q_ddot"})
    typedefs = "\n".join([aj[0], id1[0], ia[0], eom[0]])
    return (f"/* the closed-loop simulation core (parakin/runtime/c_simulation.py) */\n#define N {f}\n"
            + _PRELUDE % {"typedefs": typedefs, "aj": aj[1], "eom": eom[1], "id1": id1[1], "ia": ia[1],
                          "prefix": prefix})
