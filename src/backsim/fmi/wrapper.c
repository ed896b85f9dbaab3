/* backsim's FMI 2.0 wrapper: model exchange and co-simulation around the model's C code.
 *
 * This file follows the C code that CasADi generates for the model's functions
 * (backsim.fmi.source): the DAE in the FMU's variables
 *
 *     der(x) = f(t, x, u, z, p),   0 = g(t, x, u, z, p),   e = s(t, x, u, z, p)
 *
 * (x the states, u the inputs, z the tearing variables of the algebraic loops scaled by
 * their nominal values, p the parameters followed by t_seg and the modes of the locked
 * switches, e their switching functions), the values of all variables, and the blocks
 * of the initialization problem. The tables of the model are inserted where the marker
 * line below stands.
 *
 * - The algebraic loops are solved inside the FMU by a damped Newton method on z, from
 *   the last solution, whenever a value is asked for (fmi2GetDerivatives, fmi2GetReal).
 * - Initialization (fmi2ExitInitializationMode) solves the initialization problem block
 *   by block, as backsim's simulator does (steady state or start values, as compiled),
 *   and searches the switch settings that agree with their switching functions.
 * - Each switch is an event indicator; fmi2NewDiscreteStates sets the modes to the side
 *   each switching function is on (a switch at e == 0 belongs to the e >= 0 side).
 * - Co-simulation integrates with an embedded Dormand-Prince 5(4) method with step-size
 *   control (the tolerance of fmi2SetupExperiment, else 1e-8; absolute tolerance: that
 *   times each state's nominal value); a switch found within a step is located by
 *   bisection on the step's Hermite interpolant and the step is cut there. Inputs are
 *   held, or interpolated to first order where fmi2SetRealInputDerivatives gives slopes.
 *
 * The FMI 2.0 declarations are written here from the FMI 2.0.4 standard (fmi2TypesPlatform.h
 * and fmi2FunctionTypes.h, "default" platform); the fmi2* functions are the only symbols
 * the shared library exports (it is compiled with -fvisibility=hidden).
 */

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- FMI 2.0 types (fmi2TypesPlatform.h, fmi2FunctionTypes.h) ---- */

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum {
  fmi2DoStepStatus,
  fmi2PendingStatus,
  fmi2LastSuccessfulTime,
  fmi2Terminated
} fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
  const fmi2CallbackLogger logger;
  const fmi2CallbackAllocateMemory allocateMemory;
  const fmi2CallbackFreeMemory freeMemory;
  const fmi2StepFinished stepFinished;
  const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef struct {
  fmi2Boolean newDiscreteStatesNeeded;
  fmi2Boolean terminateSimulation;
  fmi2Boolean nominalsOfContinuousStatesChanged;
  fmi2Boolean valuesOfContinuousStatesChanged;
  fmi2Boolean nextEventTimeDefined;
  fmi2Real nextEventTime;
} fmi2EventInfo;

#define FMI2_EXPORT __attribute__((visibility("default")))

/* ---- the model's tables ---- */

typedef int (*bs_eval_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                          casadi_real *w, int mem);
typedef int (*bs_work_fn)(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw,
                          casadi_int *sz_w);

/* One block of the initialization problem: (tears, w, p, t, u, x_start) -> (residual,
   Jacobian, values); a block without tears only computes values. */
typedef struct {
  bs_eval_fn eval;
  int n_tears;
  const int *tears;     /* positions in w of the tearing variables */
  const double *nominal; /* their nominal values (Newton step scale) */
  int n_targets;
  const int *targets; /* positions in w of the values computed */
  const char *equations;
} bs_block;

#define DIM(n) ((n) > 0 ? (n) : 1)

/* @BACKSIM_MODEL_TABLES@ */

#define BS_NPALL (BS_NP + 1 + BS_NG)
#define BS_NR (BS_NP + BS_NU + BS_NV)
/* Offset of every event indicator (far below any physical value): a switching function
   that is exactly zero over a stretch is no root, and e == 0 belongs to e >= 0. */
#define BS_TINY 1e-300
#define BS_DEFAULT_TOLERANCE 1e-8
#define BS_MAX_STEPS 10000000L
#define BS_MAX_EVENTS 100000L
#define BS_MAX_SETTLE 50

enum { PH_INSTANTIATED, PH_INIT, PH_EVENT, PH_CONTINUOUS, PH_STEP, PH_TERMINATED, PH_FAILED };

typedef struct {
  fmi2CallbackLogger logger;
  fmi2ComponentEnvironment env;
  char *name;
  fmi2Type type;
  int logging;
  int phase;
  int initialized; /* the consistent start of the present inputs and parameters */
  int quiet;       /* trial evaluations of the integrator: no messages */
  int event_iterations;
  double t;
  double tolerance;
  double p[DIM(BS_NPALL)]; /* parameters, t_seg, modes */
  uint64_t modes;
  double u[DIM(BS_NU)], du[DIM(BS_NU)], uc[DIM(BS_NU)], tc;
  double x[DIM(BS_NX)], x0[DIM(BS_NX)];
  double zs[DIM(BS_NZ)], zkeep[DIM(BS_NZ)];
  double v[DIM(BS_NV)], dx[DIM(BS_NX)], g[DIM(BS_NG)];
  int have_z, have_dx, have_v, have_g;
  double w_init[DIM(BS_NW)];
  /* Newton */
  double nz[DIM(BS_MAXT)], nr[DIM(BS_MAXT)], nrt[DIM(BS_MAXT)], nstep[DIM(BS_MAXT)];
  double ntry[DIM(BS_MAXT)], nj[DIM(BS_MAXT * BS_MAXT)], njt[DIM(BS_MAXT * BS_MAXT)];
  double nvals[DIM(BS_MAXV)];
  int npiv[DIM(BS_MAXT)];
  char why[1024];
  /* co-simulation */
  double h;
  double k[7][DIM(BS_NX)], xa[DIM(BS_NX)], xb[DIM(BS_NX)], xh[DIM(BS_NX)], err[DIM(BS_NX)];
  /* CasADi's work vectors */
  const casadi_real **arg;
  casadi_real **res;
  casadi_int *iw;
  casadi_real *w;
} bs_model;

/* ---- messages ---- */

static void bs_log(bs_model *m, fmi2Status status, const char *category, const char *fmt, ...) {
  char text[2048], escaped[4096];
  size_t i, j = 0;
  va_list args;
  if (m->quiet || !m->logger) return;
  if (status == fmi2OK && !m->logging) return;
  va_start(args, fmt);
  vsnprintf(text, sizeof text, fmt, args);
  va_end(args);
  /* The logger formats the message like printf: a literal % is written %%. */
  for (i = 0; text[i] && j + 2 < sizeof escaped; i++) {
    if (text[i] == '%') escaped[j++] = '%';
    escaped[j++] = text[i];
  }
  escaped[j] = 0;
  m->logger(m->env, m->name, status, category, escaped);
}

static const char *bs_name(fmi2ValueReference vr) {
  return vr < BS_NR ? bs_names[vr] : "(unknown)";
}

/* ---- evaluation of the generated functions ---- */

static int bs_call(bs_model *m, bs_eval_fn f, int n_in, const double **in, int n_out,
                   double **out) {
  int i;
  for (i = 0; i < n_in; i++) m->arg[i] = in[i];
  for (i = 0; i < n_out; i++) m->res[i] = out[i];
  return f(m->arg, m->res, m->iw, m->w, 0);
}

/* A DAE function (t, x, u, z, p) -> out0[, out1] at the instance's present point. */
static int bs_dae(bs_model *m, bs_eval_fn f, const double *zs, double *out0, double *out1) {
  const double *in[5];
  double *out[2];
  m->p[BS_NP] = m->t; /* t_seg: the inputs of an FMU have no segments */
  in[0] = &m->t;
  in[1] = m->x;
  in[2] = m->u;
  in[3] = zs;
  in[4] = m->p;
  out[0] = out0;
  out[1] = out1;
  return bs_call(m, f, 5, in, out1 ? 2 : 1, out);
}

static int bs_finite(const double *a, int n) {
  int i;
  for (i = 0; i < n; i++)
    if (!isfinite(a[i])) return 0;
  return 1;
}

static double bs_norm(const double *a, int n) {
  double s = 0.0;
  int i;
  for (i = 0; i < n; i++) s += a[i] * a[i];
  return sqrt(s);
}

static void bs_moved(bs_model *m) { m->have_z = m->have_dx = m->have_v = m->have_g = 0; }

static void bs_set_modes(bs_model *m, uint64_t modes) {
  int i;
  m->modes = modes;
  for (i = 0; i < BS_NG; i++) m->p[BS_NP + 1 + i] = ((modes >> i) & 1u) ? 1.0 : 0.0;
}

/* ---- Newton's method ---- */

/* Solve A y = b in place (A column-major n x n, destroyed; b becomes y); 1 if singular. */
static int bs_solve(int n, double *A, int *piv, double *b) {
  int i, j, k;
  for (k = 0; k < n; k++) {
    int p = k;
    double best = fabs(A[k + k * n]);
    for (i = k + 1; i < n; i++)
      if (fabs(A[i + k * n]) > best) best = fabs(A[i + k * n]), p = i;
    if (!(best > 0.0) || !isfinite(best)) return 1;
    piv[k] = p;
    if (p != k) {
      for (j = 0; j < n; j++) {
        double s = A[k + j * n];
        A[k + j * n] = A[p + j * n];
        A[p + j * n] = s;
      }
      {
        double s = b[k];
        b[k] = b[p];
        b[p] = s;
      }
    }
    for (i = k + 1; i < n; i++) {
      double f = A[i + k * n] / A[k + k * n];
      if (f == 0.0) continue;
      for (j = k + 1; j < n; j++) A[i + j * n] -= f * A[k + j * n];
      b[i] -= f * b[k];
    }
  }
  for (k = n - 1; k >= 0; k--) {
    double s = b[k];
    for (j = k + 1; j < n; j++) s -= A[k + j * n] * b[j];
    b[k] = s / A[k + k * n];
  }
  return 0;
}

/* A system F(z) = 0 of n equations: residual r and dense Jacobian J at z. */
typedef int (*bs_system)(bs_model *m, const void *ctx, const double *z, double *r, double *J);

/* Damped Newton method on z (n unknowns, updated in place): steps are halved until the
   residual decreases; converged when every step is below tol * (|z_i| + scale_i).
   Returns 0 when converged, 1 otherwise. */
static int bs_newton(bs_model *m, int n, double *z, const double *scale, double tol,
                     int max_iter, bs_system F, const void *ctx) {
  int it, i, ok;
  double norm0, lam;
  if (F(m, ctx, z, m->nr, m->nj) || !bs_finite(m->nr, n)) return 1;
  for (it = 0; it < max_iter; it++) {
    norm0 = bs_norm(m->nr, n);
    for (i = 0; i < n; i++) m->nstep[i] = -m->nr[i];
    if (bs_solve(n, m->nj, m->npiv, m->nstep) || !bs_finite(m->nstep, n)) return 1;
    lam = 1.0;
    for (;;) {
      for (i = 0; i < n; i++) m->ntry[i] = z[i] + lam * m->nstep[i];
      ok = !F(m, ctx, m->ntry, m->nrt, m->njt) && bs_finite(m->nrt, n);
      if ((ok && bs_norm(m->nrt, n) <= (1.0 - 1e-4 * lam) * norm0) || lam <= 1e-6) break;
      lam *= 0.5;
    }
    if (!ok) return 1;
    memcpy(z, m->ntry, sizeof(double) * n);
    memcpy(m->nr, m->nrt, sizeof(double) * n);
    memcpy(m->nj, m->njt, sizeof(double) * n * n);
    ok = 1;
    for (i = 0; i < n; i++)
      if (fabs(lam * m->nstep[i]) > tol * (fabs(z[i]) + (scale ? scale[i] : 1.0))) ok = 0;
    if (ok) return 0;
  }
  return 1;
}

/* The algebraic loops of the DAE at the present point. */
static int bs_loops(bs_model *m, const void *ctx, const double *z, double *r, double *J) {
  (void)ctx;
  return bs_dae(m, bsfmu_alg, z, r, J);
}

static int bs_need_z(bs_model *m) {
  if (m->have_z || BS_NZ == 0) {
    m->have_z = 1;
    return 0;
  }
  memcpy(m->zkeep, m->zs, sizeof m->zs);
  if (bs_newton(m, BS_NZ, m->zs, NULL, 1e-12, 50, bs_loops, NULL)) {
    memcpy(m->zs, m->zkeep, sizeof m->zs); /* the next try starts from the last solution */
    bs_log(m, fmi2Error, "logStatusError",
           "the algebraic loops of the model have no solution near the last one at t = %.17g s"
           " (Newton's method did not converge): the states or inputs are outside the "
           "range where the model holds, or the loop is singular there",
           m->t);
    return 1;
  }
  m->have_z = 1;
  return 0;
}

static int bs_checked(bs_model *m, int failed, const double *values, int n, const char *what) {
  if (failed || !bs_finite(values, n)) {
    bs_log(m, fmi2Error, "logStatusError",
           "the %s cannot be computed at t = %.17g s (division by zero or a function outside "
           "its domain)",
           what, m->t);
    return 1;
  }
  return 0;
}

static int bs_need_dx(bs_model *m) {
  if (m->have_dx) return 0;
  if (bs_need_z(m)) return 1;
  if (bs_checked(m, bs_dae(m, bsfmu_ode, m->zs, m->dx, NULL), m->dx, BS_NX,
                 "state derivatives"))
    return 1;
  m->have_dx = 1;
  return 0;
}

static int bs_need_v(bs_model *m) {
  if (m->have_v) return 0;
  if (bs_need_z(m)) return 1;
  if (bs_checked(m, bs_dae(m, bsfmu_vars, m->zs, m->v, NULL), m->v, BS_NV, "variables"))
    return 1;
  m->have_v = 1;
  return 0;
}

static int bs_need_g(bs_model *m) {
  if (m->have_g) return 0;
  if (bs_need_z(m)) return 1;
  if (bs_checked(m, bs_dae(m, bsfmu_switch, m->zs, m->g, NULL), m->g, BS_NG,
                 "switching functions"))
    return 1;
  m->have_g = 1;
  return 0;
}

/* The modes the switching functions ask for at the present point. */
static uint64_t bs_wanted(bs_model *m) {
  uint64_t bits = 0;
  int i;
  for (i = 0; i < BS_NG; i++)
    if (m->g[i] >= 0.0) bits |= (uint64_t)1 << i;
  return bits;
}

/* Set the modes to the sides of the switching functions until they agree. */
static int bs_settle(bs_model *m) {
  int n;
  for (n = 0; n < BS_MAX_SETTLE; n++) {
    uint64_t want;
    if (bs_need_g(m)) return 1;
    want = bs_wanted(m);
    if (want == m->modes) return 0;
    bs_set_modes(m, want);
    bs_moved(m);
  }
  bs_log(m, fmi2Error, "logStatusError",
         "the switches do not settle at t = %.17g s: each setting asks for another", m->t);
  return 1;
}

/* ---- initialization ---- */

static int bs_block_system(bs_model *m, const void *ctx, const double *z, double *r, double *J) {
  const bs_block *b = (const bs_block *)ctx;
  const double *in[6];
  double *out[3];
  in[0] = z;
  in[1] = m->w_init;
  in[2] = m->p;
  in[3] = &m->t;
  in[4] = m->u;
  in[5] = m->x0;
  out[0] = r;
  out[1] = J;
  out[2] = m->nvals;
  return bs_call(m, b->eval, 6, in, 3, out);
}

/* Every node at the start for the present modes, block by block (as
   backsim.simulate.initialize.initial_point); 1 with m->why set if a block fails. */
static int bs_initial_point(bs_model *m) {
  int i, k;
  memcpy(m->w_init, bs_w_guess, sizeof(double) * BS_NW);
  for (i = 0; i < BS_NX; i++) m->w_init[bs_w_state[i]] = m->x0[i];
  m->p[BS_NP] = m->t;
  for (k = 0; k < BS_NB; k++) {
    const bs_block *b = &bs_blocks[k];
    if (b->n_tears > 0) {
      for (i = 0; i < b->n_tears; i++) m->nz[i] = m->w_init[b->tears[i]];
      if (bs_newton(m, b->n_tears, m->nz, b->nominal, 1e-10, 100, bs_block_system, b)) {
        snprintf(m->why, sizeof m->why,
                 "Newton's method did not converge in the block of %d equations: %s",
                 b->n_tears + b->n_targets, b->equations);
        return 1;
      }
      for (i = 0; i < b->n_tears; i++) m->w_init[b->tears[i]] = m->nz[i];
    }
    if (bs_block_system(m, b, m->nz, m->nr, m->nj) || !bs_finite(m->nvals, b->n_targets)) {
      snprintf(m->why, sizeof m->why,
               "a value cannot be computed (division by zero or a function outside its "
               "domain) from: %s",
               b->equations);
      return 1;
    }
    for (i = 0; i < b->n_targets; i++) m->w_init[b->targets[i]] = m->nvals[i];
  }
  return 0;
}

static uint64_t bs_start_modes(bs_model *m) {
  const double *in[4];
  double *out[1];
  uint64_t bits = 0;
  int i;
  in[0] = m->w_init;
  in[1] = m->p;
  in[2] = &m->t;
  in[3] = m->u;
  out[0] = m->g;
  if (bs_call(m, bsfmu_init_switch, 4, in, 1, out)) return m->modes;
  for (i = 0; i < BS_NG; i++)
    if (m->g[i] >= 0.0) bits |= (uint64_t)1 << i;
  return bits;
}

static int bs_popcount(uint64_t a) {
  int n = 0;
  while (a) n += (int)(a & 1u), a >>= 1;
  return n;
}

/* The consistent start: initial point and modes that agree (an event iteration at the
   start, as backsim.simulate.initialize.consistent_start: the modes follow the switching
   functions; where that cycles or fails, every other setting of up to 6 switches is
   tried, nearest first). */
static int bs_start(bs_model *m) {
  enum { EXHAUSTIVE = 6, FOLLOW = 20 };
  uint64_t tried[FOLLOW + (1 << EXHAUSTIVE)], current, next;
  int n_tried = 0, attempt, i, exhaustive = BS_NG <= EXHAUSTIVE;
  int attempts = FOLLOW + (exhaustive ? (1 << BS_NG) : 0);
  m->why[0] = 0;
  memcpy(m->w_init, bs_w_guess, sizeof(double) * BS_NW);
  for (i = 0; i < BS_NX; i++) m->w_init[bs_w_state[i]] = m->x0[i];
  bs_set_modes(m, 0);
  m->p[BS_NP] = m->t;
  current = bs_start_modes(m);
  for (attempt = 0; attempt < attempts; attempt++) {
    int ok, seen = 0;
    tried[n_tried++] = current;
    bs_set_modes(m, current);
    ok = !bs_initial_point(m);
    if (ok) {
      next = bs_start_modes(m);
      if (next == current) {
        for (i = 0; i < BS_NX; i++) m->x[i] = m->w_init[bs_w_state[i]];
        for (i = 0; i < BS_NZ; i++) m->zs[i] = m->w_init[bs_w_tear[i]] / bs_z_nominal[i];
        bs_moved(m);
        m->initialized = 1;
        return bs_need_z(m);
      }
      for (i = 0; i < n_tried; i++) seen |= tried[i] == next;
      if (!seen) {
        current = next;
        continue;
      }
    }
    if (!exhaustive) break;
    {
      int best = -1, d;
      uint64_t s, pick = 0;
      for (s = 0; s < ((uint64_t)1 << BS_NG); s++) {
        for (seen = 0, i = 0; i < n_tried; i++) seen |= tried[i] == s;
        if (seen) continue;
        d = bs_popcount(s ^ current);
        if (best < 0 || d < best) best = d, pick = s;
      }
      if (best < 0) break;
      current = pick;
    }
  }
  bs_log(m, fmi2Error, "logStatusError",
         "initialization failed at t = %.17g s: %s%s", m->t,
         BS_NG ? "no setting of the switches gives a consistent initial point. " : "",
         m->why[0] ? m->why : "the switching functions contradict every setting");
  return 1;
}

/* ---- co-simulation: Dormand-Prince 5(4) ---- */

static int bs_rhs(bs_model *m, double t, const double *x, double *dx) {
  int i;
  for (i = 0; i < BS_NU; i++) m->u[i] = m->uc[i] + m->du[i] * (t - m->tc);
  m->t = t;
  memcpy(m->x, x, sizeof(double) * BS_NX);
  bs_moved(m);
  if (bs_need_dx(m)) return 1;
  memcpy(dx, m->dx, sizeof(double) * BS_NX);
  return 0;
}

/* One step of size h from (t, x) with k[0] = f(t, x): x + h * sum(b k) into out, the
   error estimate into m->err, k[6] = f(t + h, out). 1 if an evaluation fails. */
static int bs_dopri(bs_model *m, double t, double h, const double *x, double *out) {
  static const double c[7] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0, 1.0};
  static const double a[7][6] = {
      {0},
      {1.0 / 5},
      {3.0 / 40, 9.0 / 40},
      {44.0 / 45, -56.0 / 15, 32.0 / 9},
      {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
      {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
      {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}};
  static const double e[7] = {71.0 / 57600,  0.0,         -71.0 / 16695, 71.0 / 1920,
                              -17253.0 / 339200, 22.0 / 525, -1.0 / 40};
  int s, j, i;
  for (s = 1; s < 7; s++) {
    for (i = 0; i < BS_NX; i++) {
      double sum = 0.0;
      for (j = 0; j < s; j++) sum += a[s][j] * m->k[j][i];
      m->xh[i] = x[i] + h * sum;
    }
    if (s == 6) memcpy(out, m->xh, sizeof(double) * BS_NX);
    if (bs_rhs(m, t + c[s] * h, m->xh, m->k[s])) return 1;
  }
  for (i = 0; i < BS_NX; i++) {
    double sum = 0.0;
    for (j = 0; j < 7; j++) sum += e[j] * m->k[j][i];
    m->err[i] = h * sum;
  }
  return 0;
}

static double bs_error(bs_model *m, double rtol, const double *x, const double *xn) {
  double s = 0.0;
  int i;
  for (i = 0; i < BS_NX; i++) {
    double sc = rtol * bs_x_nominal[i] + rtol * fmax(fabs(x[i]), fabs(xn[i]));
    s += (m->err[i] / sc) * (m->err[i] / sc);
  }
  return BS_NX ? sqrt(s / BS_NX) : 0.0;
}

/* The cubic Hermite interpolant of the step (x0, k0) -> (x1, k1) at theta in [0, 1]. */
static void bs_hermite(double theta, double h, const double *x0, const double *k0,
                       const double *x1, const double *k1, double *out) {
  double t2 = theta * theta, t3 = t2 * theta;
  double h00 = 2 * t3 - 3 * t2 + 1, h10 = t3 - 2 * t2 + theta, h01 = -2 * t3 + 3 * t2,
         h11 = t3 - t2;
  int i;
  for (i = 0; i < BS_NX; i++)
    out[i] = h00 * x0[i] + h10 * h * k0[i] + h01 * x1[i] + h11 * h * k1[i];
}

/* Whether a switching function at (t, x) is on the other side than its mode says. */
static int bs_crossed_at(bs_model *m, double t, const double *x, uint64_t *want) {
  int i;
  for (i = 0; i < BS_NU; i++) m->u[i] = m->uc[i] + m->du[i] * (t - m->tc);
  m->t = t;
  memcpy(m->x, x, sizeof(double) * BS_NX);
  bs_moved(m);
  if (bs_need_g(m)) return 1; /* no solution there: cut the step before it */
  *want = bs_wanted(m);
  return *want != m->modes;
}

static int bs_fail(bs_model *m, const char *fmt, double t) {
  m->quiet = 0;
  bs_log(m, fmi2Error, "logStatusError", fmt, t);
  return 1;
}

/* The end of a communication step: time, states, the inputs there, the step size the
   next step starts with. */
static void bs_arrive(bs_model *m, double t_end, const double *x, double h) {
  int i;
  m->quiet = 0;
  m->h = h;
  m->t = t_end;
  memcpy(m->x, x, sizeof(double) * BS_NX);
  for (i = 0; i < BS_NU; i++) m->u[i] = m->uc[i] + m->du[i] * (t_end - m->tc);
  bs_moved(m);
}

/* Integrate from m->t to t_end with the inputs m->uc + m->du * (t - m->tc). */
static int bs_advance(bs_model *m, double t_end) {
  double t = m->t, h = m->h, rtol = m->tolerance, err, fac, span;
  long steps = 0, events = 0;
  uint64_t want;
  double *x = m->xa, *xn = m->xb;
  memcpy(x, m->x, sizeof(double) * BS_NX);
  if (bs_settle(m)) return 1; /* the inputs may have jumped at the communication point */
  if (BS_NX == 0) { /* a purely algebraic model: its value at the end */
    bs_arrive(m, t_end, x, h);
    return bs_settle(m);
  }
  if (bs_rhs(m, t, x, m->k[0])) return 1;
  if (!(h > 0.0)) { /* a first step from the sizes of x and f (Hairer, Norsett, Wanner) */
    double d0 = 0.0, d1 = 0.0, sc;
    int i;
    for (i = 0; i < BS_NX; i++) {
      sc = rtol * (bs_x_nominal[i] + fabs(x[i]));
      d0 += (x[i] / sc) * (x[i] / sc);
      d1 += (m->k[0][i] / sc) * (m->k[0][i] / sc);
    }
    d0 = sqrt(d0 / BS_NX), d1 = sqrt(d1 / BS_NX);
    h = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  }
  m->quiet = 1;
  while ((span = t_end - t) > 1e-13 * fmax(1.0, fabs(t_end))) {
    if (++steps > BS_MAX_STEPS)
      return bs_fail(m, "more than 10^7 steps in one communication step at t = %.17g s: "
                        "the model is too stiff for the co-simulation integrator; use the "
                        "model exchange FMU with a stiff solver", t);
    if (1.01 * h >= span) h = span;
    if (bs_dopri(m, t, h, x, xn)) {
      h *= 0.25;
      if (h < 1e-14 * fmax(1.0, fabs(t)))
        return bs_fail(m, "the model cannot be evaluated after t = %.17g s (the algebraic "
                          "loops have no solution, or a value is not finite)", t);
      continue;
    }
    err = bs_error(m, rtol, x, xn);
    if (!(err <= 1.0)) {
      h *= isfinite(err) ? fmax(0.2, 0.9 * pow(err, -0.2)) : 0.25;
      if (h < 1e-14 * fmax(1.0, fabs(t)))
        return bs_fail(m, "the step size fell below round-off at t = %.17g s", t);
      continue;
    }
    if (BS_NG > 0 && bs_crossed_at(m, t + h, xn, &want)) {
      /* A switch within the step: bisect the interpolant, cut the step just past it. */
      double lo = 0.0, hi = 1.0, mid;
      uint64_t at_hi = want;
      int n;
      memcpy(m->k[1], m->k[6], sizeof(double) * BS_NX); /* f at the end of the step */
      for (n = 0; n < 80 && (hi - lo) * h > 1e-13 * fmax(1.0, fabs(t)); n++) {
        mid = 0.5 * (lo + hi);
        bs_hermite(mid, h, x, m->k[0], xn, m->k[1], m->xh);
        if (bs_crossed_at(m, t + mid * h, m->xh, &want))
          hi = mid, at_hi = want;
        else
          lo = mid;
      }
      if (bs_dopri(m, t, hi * h, x, xn))
        return bs_fail(m, "the model cannot be evaluated at a switch near t = %.17g s", t);
      t += hi * h;
      memcpy(x, xn, sizeof(double) * BS_NX);
      if (!bs_crossed_at(m, t, x, &want)) /* the interpolant's side, not yet the step's */
        bs_set_modes(m, at_hi);
      if (++events > BS_MAX_EVENTS)
        return bs_fail(m, "more than 10^5 switch events in one communication step at "
                          "t = %.17g s: a switch chatters", t);
      m->quiet = 0;
      if (bs_settle(m)) return 1;
      m->quiet = 1;
      if (bs_rhs(m, t, x, m->k[0]))
        return bs_fail(m, "the model cannot be evaluated after the switch at t = %.17g s", t);
      continue;
    }
    t += h;
    memcpy(x, xn, sizeof(double) * BS_NX);
    memcpy(m->k[0], m->k[6], sizeof(double) * BS_NX);
    fac = err > 0.0 ? 0.9 * pow(err, -0.2) : 5.0;
    h *= fmin(5.0, fmax(0.2, fac));
  }
  m->quiet = 0;
  bs_arrive(m, t_end, x, h);
  return 0;
}

/* ---- the FMI 2.0 functions ---- */

static void bs_defaults(bs_model *m) {
  int i;
  memcpy(m->p, bs_p_start, sizeof(double) * BS_NP);
  memcpy(m->u, bs_u_start, sizeof(double) * BS_NU);
  memset(m->du, 0, sizeof m->du);
  memcpy(m->x0, bs_x_start, sizeof(double) * BS_NX);
  memcpy(m->x, bs_x_start, sizeof(double) * BS_NX);
  for (i = 0; i < BS_NZ; i++) m->zs[i] = bs_w_guess[bs_w_tear[i]] / bs_z_nominal[i];
  bs_set_modes(m, 0);
  m->t = 0.0;
  m->tolerance = BS_DEFAULT_TOLERANCE;
  m->h = 0.0;
  m->initialized = 0;
  m->event_iterations = 0;
  m->phase = PH_INSTANTIATED;
  bs_moved(m);
}

FMI2_EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
FMI2_EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                                           const fmi2String categories[]) {
  (void)n;
  (void)categories;
  ((bs_model *)c)->logging = loggingOn;
  return fmi2OK;
}

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
  bs_model *m;
  casadi_int n_arg = 0, n_res = 0, n_iw = 0, n_w = 0;
  int i;
  (void)fmuResourceLocation;
  (void)visible;
  if (!fmuGUID || strcmp(fmuGUID, BS_GUID) != 0) {
    if (functions && functions->logger)
      functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                        "logStatusError",
                        "the GUID %s does not belong to this binary (%s): the FMU is damaged",
                        fmuGUID ? fmuGUID : "(none)", BS_GUID);
    return NULL;
  }
  m = (bs_model *)calloc(1, sizeof(bs_model));
  if (!m) return NULL;
  for (i = 0; i < BS_NFUN; i++) {
    casadi_int a = 0, r = 0, iw = 0, w = 0;
    bs_work_fns[i](&a, &r, &iw, &w);
    if (a > n_arg) n_arg = a;
    if (r > n_res) n_res = r;
    if (iw > n_iw) n_iw = iw;
    if (w > n_w) n_w = w;
  }
  m->arg = (const casadi_real **)calloc((size_t)n_arg + 6, sizeof(casadi_real *));
  m->res = (casadi_real **)calloc((size_t)n_res + 3, sizeof(casadi_real *));
  m->iw = (casadi_int *)calloc((size_t)n_iw + 1, sizeof(casadi_int));
  m->w = (casadi_real *)calloc((size_t)n_w + 1, sizeof(casadi_real));
  m->name = (char *)malloc(strlen(instanceName ? instanceName : "") + 1);
  if (!m->arg || !m->res || !m->iw || !m->w || !m->name) {
    free((void *)m->arg), free(m->res), free(m->iw), free(m->w), free(m->name), free(m);
    return NULL;
  }
  strcpy(m->name, instanceName ? instanceName : "");
  m->logger = functions ? functions->logger : NULL;
  m->env = functions ? functions->componentEnvironment : NULL;
  m->type = fmuType;
  m->logging = loggingOn;
  bs_defaults(m);
  return m;
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) {
  bs_model *m = (bs_model *)c;
  if (!m) return;
  free((void *)m->arg), free(m->res), free(m->iw), free(m->w), free(m->name), free(m);
}

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  bs_model *m = (bs_model *)c;
  (void)stopTimeDefined;
  (void)stopTime;
  if (toleranceDefined && tolerance > 0.0) m->tolerance = tolerance;
  m->t = startTime;
  m->initialized = 0;
  bs_moved(m);
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  bs_model *m = (bs_model *)c;
  m->phase = PH_INIT;
  m->initialized = 0;
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  bs_model *m = (bs_model *)c;
  if (!m->initialized && bs_start(m)) {
    m->phase = PH_FAILED;
    return fmi2Error;
  }
  m->phase = m->type == fmi2ModelExchange ? PH_EVENT : PH_STEP;
  m->tc = m->t;
  memcpy(m->uc, m->u, sizeof m->u);
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
  ((bs_model *)c)->phase = PH_TERMINATED;
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) {
  bs_defaults((bs_model *)c);
  return fmi2OK;
}

static fmi2Status bs_no_such(bs_model *m, size_t nvr, const char *type) {
  if (nvr == 0) return fmi2OK;
  bs_log(m, fmi2Error, "logStatusError", "the FMU has no %s variables", type);
  return fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[]) {
  bs_model *m = (bs_model *)c;
  size_t i;
  for (i = 0; i < nvr; i++) {
    fmi2ValueReference r = vr[i];
    if (r < BS_NP) {
      value[i] = m->p[r];
    } else if (r < BS_NP + BS_NU) {
      value[i] = m->u[r - BS_NP];
    } else if (r < BS_NR) {
      int j = (int)(r - BS_NP - BS_NU), s = bs_v_state[j];
      if (m->phase == PH_INSTANTIATED) {
        value[i] = s >= 0 ? m->x0[s] : 0.0;
        continue;
      }
      if (!m->initialized && m->phase == PH_INIT && bs_start(m)) return fmi2Error;
      if (bs_need_v(m)) return fmi2Error;
      value[i] = m->v[j];
    } else {
      bs_log(m, fmi2Error, "logStatusError", "no variable has the value reference %u", r);
      return fmi2Error;
    }
  }
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]) {
  bs_model *m = (bs_model *)c;
  int starting = m->phase == PH_INSTANTIATED || m->phase == PH_INIT;
  size_t i;
  for (i = 0; i < nvr; i++) {
    fmi2ValueReference r = vr[i];
    if (r < BS_NP) {
      m->p[r] = value[i];
    } else if (r < BS_NP + BS_NU) {
      m->u[r - BS_NP] = value[i];
      m->uc[r - BS_NP] = value[i];
      m->du[r - BS_NP] = 0.0; /* until fmi2SetRealInputDerivatives gives a slope */
    } else if (r < BS_NR && bs_v_state[r - BS_NP - BS_NU] >= 0 && starting) {
      m->x0[bs_v_state[r - BS_NP - BS_NU]] = value[i];
    } else {
      bs_log(m, fmi2Error, "logStatusError",
             r < BS_NR ? "%s is computed by the model and cannot be set%s"
                       : "no variable has the value reference %s%s",
             bs_name(r),
             r < BS_NR && bs_v_state[r - BS_NP - BS_NU] >= 0
                 ? " after initialization (use fmi2SetContinuousStates)"
                 : "");
      return fmi2Error;
    }
    if (starting) m->initialized = 0;
  }
  bs_moved(m);
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Integer value[]) {
  (void)vr, (void)value;
  return bs_no_such((bs_model *)c, nvr, "Integer");
}
FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Boolean value[]) {
  (void)vr, (void)value;
  return bs_no_such((bs_model *)c, nvr, "Boolean");
}
FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[],
                                     size_t nvr, fmi2String value[]) {
  (void)vr, (void)value;
  return bs_no_such((bs_model *)c, nvr, "String");
}
FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Integer value[]) {
  (void)vr, (void)value;
  return bs_no_such((bs_model *)c, nvr, "Integer");
}
FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Boolean value[]) {
  (void)vr, (void)value;
  return bs_no_such((bs_model *)c, nvr, "Boolean");
}
FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[],
                                     size_t nvr, const fmi2String value[]) {
  (void)vr, (void)value;
  return bs_no_such((bs_model *)c, nvr, "String");
}

static fmi2Status bs_unsupported(fmi2Component c, const char *what) {
  bs_log((bs_model *)c, fmi2Error, "logStatusError", "%s is not supported by this FMU", what);
  return fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
  (void)s;
  return bs_unsupported(c, "fmi2GetFMUstate");
}
FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
  (void)s;
  return bs_unsupported(c, "fmi2SetFMUstate");
}
FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
  (void)s;
  return bs_unsupported(c, "fmi2FreeFMUstate");
}
FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
  (void)s, (void)n;
  return bs_unsupported(c, "fmi2SerializedFMUstateSize");
}
FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[],
                                             size_t n) {
  (void)s, (void)b, (void)n;
  return bs_unsupported(c, "fmi2SerializeFMUstate");
}
FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *s) {
  (void)s, (void)b, (void)n;
  return bs_unsupported(c, "fmi2DeSerializeFMUstate");
}
FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                    const fmi2ValueReference u[], size_t nu,
                                                    const fmi2ValueReference z[], size_t nz,
                                                    const fmi2Real dv[], fmi2Real dz[]) {
  (void)u, (void)nu, (void)z, (void)nz, (void)dv, (void)dz;
  return bs_unsupported(c, "fmi2GetDirectionalDerivative");
}

/* ---- model exchange ---- */

FMI2_EXPORT fmi2Status fmi2EnterEventMode(fmi2Component c) {
  ((bs_model *)c)->phase = PH_EVENT;
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
  bs_model *m = (bs_model *)c;
  uint64_t want;
  info->newDiscreteStatesNeeded = fmi2False;
  info->terminateSimulation = fmi2False;
  info->nominalsOfContinuousStatesChanged = fmi2False;
  info->valuesOfContinuousStatesChanged = fmi2False;
  info->nextEventTimeDefined = fmi2False;
  info->nextEventTime = 0.0;
  if (BS_NG == 0) return fmi2OK;
  if (bs_need_g(m)) return fmi2Error;
  want = bs_wanted(m);
  if (want == m->modes) {
    m->event_iterations = 0;
    return fmi2OK;
  }
  if (++m->event_iterations > BS_MAX_SETTLE) {
    bs_log(m, fmi2Error, "logStatusError",
           "the switches do not settle at t = %.17g s: each setting asks for another", m->t);
    return fmi2Error;
  }
  bs_log(m, fmi2OK, "logEvents", "switches change at t = %.17g s", m->t);
  bs_set_modes(m, want);
  bs_moved(m);
  info->newDiscreteStatesNeeded = fmi2True; /* until the modes agree with the new point */
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
  ((bs_model *)c)->phase = PH_CONTINUOUS;
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior,
                                                   fmi2Boolean *enterEventMode,
                                                   fmi2Boolean *terminateSimulation) {
  (void)c, (void)noSetPrior;
  *enterEventMode = fmi2False;
  *terminateSimulation = fmi2False;
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
  bs_model *m = (bs_model *)c;
  m->t = time;
  bs_moved(m);
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
  bs_model *m = (bs_model *)c;
  if (nx != BS_NX) return bs_unsupported(c, "a number of states other than the FMU's");
  memcpy(m->x, x, sizeof(double) * nx);
  bs_moved(m);
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
  bs_model *m = (bs_model *)c;
  if (nx != BS_NX) return bs_unsupported(c, "a number of states other than the FMU's");
  if (bs_need_dx(m)) return fmi2Error;
  memcpy(derivatives, m->dx, sizeof(double) * nx);
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real indicators[],
                                              size_t ni) {
  bs_model *m = (bs_model *)c;
  size_t i;
  if (ni != BS_NG) return bs_unsupported(c, "a number of event indicators other than the FMU's");
  if (bs_need_g(m)) return fmi2Error;
  for (i = 0; i < ni; i++) indicators[i] = m->g[i] + BS_TINY;
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
  bs_model *m = (bs_model *)c;
  if (nx != BS_NX) return bs_unsupported(c, "a number of states other than the FMU's");
  memcpy(x, m->x, sizeof(double) * nx);
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[],
                                                         size_t nx) {
  if (nx != BS_NX) return bs_unsupported(c, "a number of states other than the FMU's");
  memcpy(x, bs_x_nominal, sizeof(double) * nx);
  return fmi2OK;
}

/* ---- co-simulation ---- */

FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
                                                   const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[]) {
  bs_model *m = (bs_model *)c;
  size_t i;
  for (i = 0; i < nvr; i++) {
    if (vr[i] < BS_NP || vr[i] >= BS_NP + BS_NU || order[i] != 1) {
      bs_log(m, fmi2Error, "logStatusError",
             "fmi2SetRealInputDerivatives: %s is not an input, or order %d is not 1 (the "
             "FMU interpolates its inputs to first order)",
             bs_name(vr[i]), (int)order[i]);
      return fmi2Error;
    }
    m->du[vr[i] - BS_NP] = value[i];
  }
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                    const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
  (void)vr, (void)nvr, (void)order, (void)value;
  return bs_unsupported(c, "fmi2GetRealOutputDerivatives");
}

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
  bs_model *m = (bs_model *)c;
  (void)noSetFMUStatePriorToCurrentCommunicationPoint;
  if (m->phase != PH_STEP) {
    bs_log(m, fmi2Error, "logStatusError",
           "fmi2DoStep before initialization or after a failed step");
    return fmi2Error;
  }
  m->t = m->tc = currentCommunicationPoint;
  memcpy(m->uc, m->u, sizeof m->u);
  if (bs_advance(m, currentCommunicationPoint + communicationStepSize)) {
    m->phase = PH_FAILED;
    return fmi2Error;
  }
  return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
  return bs_unsupported(c, "fmi2CancelStep");
}
FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
  (void)s, (void)v;
  return bs_unsupported(c, "fmi2GetStatus");
}
FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
  if (s != fmi2LastSuccessfulTime) return bs_unsupported(c, "this fmi2GetRealStatus kind");
  *v = ((bs_model *)c)->t;
  return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Integer *v) {
  (void)s, (void)v;
  return bs_unsupported(c, "fmi2GetIntegerStatus");
}
FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Boolean *v) {
  if (s != fmi2Terminated) return bs_unsupported(c, "this fmi2GetBooleanStatus kind");
  *v = fmi2False;
  return fmi2OK;
}
FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                           fmi2String *v) {
  (void)s, (void)v;
  return bs_unsupported(c, "fmi2GetStringStatus");
}
