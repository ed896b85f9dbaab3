/* backsim's compiled integration driver: SUNDIALS IDA on the model's generated C code.
 *
 * Appended to the C code that CasADi generates for the functions backsim_residual,
 * backsim_jacobian and backsim_roots (see backsim/simulate/functions.py), compiled once
 * per model structure and linked against the SUNDIALS libraries that scikit-SUNDAE
 * ships. Python (backsim/simulate/native.py) calls it through ctypes once per stretch
 * between restarts: the residual, the Jacobian and the root functions are evaluated
 * here, without a call back into Python.
 *
 * The SUNDIALS 7 declarations below are the few this driver needs (the wheel ships the
 * libraries, not the headers); the types match scikit-SUNDAE's build (double, int
 * indices, no MPI).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef double sunrealtype;
typedef int sunindextype;
typedef int sunbooleantype;
typedef int SUNComm;
typedef int SUNErrCode;
typedef struct _generic_N_Vector *N_Vector;
typedef struct _generic_SUNMatrix *SUNMatrix;
typedef struct _generic_SUNLinearSolver *SUNLinearSolver;
typedef struct SUNContext_ *SUNContext;
typedef int (*IDAResFn)(sunrealtype, N_Vector, N_Vector, N_Vector, void *);
typedef int (*IDARootFn)(sunrealtype, N_Vector, N_Vector, sunrealtype *, void *);
typedef int (*IDALsJacFn)(sunrealtype, sunrealtype, N_Vector, N_Vector, N_Vector, SUNMatrix,
                          void *, N_Vector, N_Vector, N_Vector);
typedef void (*SUNErrHandlerFn)(int, const char *, const char *, const char *, SUNErrCode,
                                void *, SUNContext);

SUNErrCode SUNContext_Create(SUNComm, SUNContext *);
SUNErrCode SUNContext_Free(SUNContext *);
SUNErrCode SUNContext_ClearErrHandlers(SUNContext);
SUNErrCode SUNContext_PushErrHandler(SUNContext, SUNErrHandlerFn, void *);
N_Vector N_VNew_Serial(sunindextype, SUNContext);
sunrealtype *N_VGetArrayPointer(N_Vector);
void N_VDestroy(N_Vector);
SUNMatrix SUNDenseMatrix(sunindextype, sunindextype, SUNContext);
sunrealtype *SUNDenseMatrix_Data(SUNMatrix);
void SUNMatDestroy(SUNMatrix);
SUNLinearSolver SUNLinSol_Dense(N_Vector, SUNMatrix, SUNContext);
SUNErrCode SUNLinSolFree(SUNLinearSolver);
void *IDACreate(SUNContext);
int IDAInit(void *, IDAResFn, sunrealtype, N_Vector, N_Vector);
int IDAReInit(void *, sunrealtype, N_Vector, N_Vector);
int IDASStolerances(void *, sunrealtype, sunrealtype);
int IDASetUserData(void *, void *);
int IDASetLinearSolver(void *, SUNLinearSolver, SUNMatrix);
int IDASetJacFn(void *, IDALsJacFn);
int IDASetId(void *, N_Vector);
int IDASetSuppressAlg(void *, sunbooleantype);
int IDASetMaxNumSteps(void *, long int);
int IDASetMaxStep(void *, sunrealtype);
int IDASetInitStep(void *, sunrealtype);
int IDASetStopTime(void *, sunrealtype);
int IDAClearStopTime(void *);
int IDARootInit(void *, int, IDARootFn);
int IDAGetRootInfo(void *, int *);
int IDASolve(void *, sunrealtype, sunrealtype *, N_Vector, N_Vector, int);
int IDAGetNumSteps(void *, long int *);
int IDAGetNumResEvals(void *, long int *);
int IDAGetNumJacEvals(void *, long int *);
int IDAGetNumErrTestFails(void *, long int *);
int IDAGetNumNonlinSolvConvFails(void *, long int *);
void IDAFree(void **);

#define IDA_NORMAL 1
#define IDA_ROOT_RETURN 2
#define IDA_TOO_MUCH_WORK -1

typedef struct {
  void *mem;
  SUNContext ctx;
  N_Vector yy, yp, id;
  SUNMatrix A;
  SUNLinearSolver LS;
  int n, nx, nroots, np, nb, started, solved;
  double *p, *bounds;
  const casadi_real **arg;
  casadi_real **res;
  casadi_int *iw;
  casadi_real *w;
  int *rootinfo;
  long counts[5]; /* steps, residuals, Jacobians, error-test and convergence failures */
  char message[600];
} bs_handle;

static void bs_error_handler(int line, const char *func, const char *file, const char *msg,
                             SUNErrCode code, void *data, SUNContext ctx) {
  bs_handle *h = (bs_handle *)data;
  (void)line, (void)file, (void)code, (void)ctx;
  snprintf(h->message, sizeof(h->message), "%s: %s", func ? func : "IDA", msg ? msg : "");
}

static int bs_finite(const double *v, int n) {
  for (int i = 0; i < n; ++i)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* The inputs every model function takes first: t, y, y' and the parameters. */
static void bs_point(bs_handle *h, const double *tt, N_Vector yy, N_Vector yp) {
  h->arg[0] = tt;
  h->arg[1] = N_VGetArrayPointer(yy);
  h->arg[2] = N_VGetArrayPointer(yp);
  h->arg[3] = h->p;
}

static int bs_residual_cb(sunrealtype t, N_Vector yy, N_Vector yp, N_Vector rr, void *data) {
  bs_handle *h = (bs_handle *)data;
  double tt = t;
  bs_point(h, &tt, yy, yp);
  h->res[0] = N_VGetArrayPointer(rr);
  if (backsim_residual(h->arg, h->res, h->iw, h->w, 0)) return -1;
  return bs_finite(h->res[0], h->n) ? 0 : 1; /* 1: recoverable, IDA cuts the step */
}

static int bs_jacobian_cb(sunrealtype t, sunrealtype cj, N_Vector yy, N_Vector yp, N_Vector rr,
                          SUNMatrix J, void *data, N_Vector t1, N_Vector t2, N_Vector t3) {
  bs_handle *h = (bs_handle *)data;
  double tt = t, c = cj;
  (void)yp, (void)rr, (void)t1, (void)t2, (void)t3;
  h->arg[0] = &tt;
  h->arg[1] = N_VGetArrayPointer(yy);
  h->arg[2] = &c;
  h->arg[3] = h->p;
  h->res[0] = SUNDenseMatrix_Data(J); /* both column-major, n x n */
  if (backsim_jacobian(h->arg, h->res, h->iw, h->w, 0)) return -1;
  return bs_finite(h->res[0], h->n * h->n) ? 0 : 1;
}

static int bs_roots_cb(sunrealtype t, N_Vector yy, N_Vector yp, sunrealtype *g, void *data) {
  bs_handle *h = (bs_handle *)data;
  double tt = t;
  bs_point(h, &tt, yy, yp);
  h->arg[4] = h->bounds;
  h->res[0] = g;
  return backsim_roots(h->arg, h->res, h->iw, h->w, 0) ? -1 : 0;
}

static void bs_grow(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w, casadi_int a2,
                    casadi_int r2, casadi_int i2, casadi_int w2) {
  if (a2 > *a) *a = a2;
  if (r2 > *r) *r = r2;
  if (i2 > *i) *i = i2;
  if (w2 > *w) *w = w2;
}

void bs_free(void *ptr);

void *bs_create(int n, int nx, int nroots, int np, int nb, double rtol, double atol,
                long max_steps, double max_step, double first_step) {
  bs_handle *h = (bs_handle *)calloc(1, sizeof(bs_handle));
  if (!h) return NULL;
  casadi_int sa = 0, sr = 0, si = 0, sw = 0, a, r, i, w;
  backsim_residual_work(&a, &r, &i, &w);
  bs_grow(&sa, &sr, &si, &sw, a, r, i, w);
  backsim_jacobian_work(&a, &r, &i, &w);
  bs_grow(&sa, &sr, &si, &sw, a, r, i, w);
  backsim_roots_work(&a, &r, &i, &w);
  bs_grow(&sa, &sr, &si, &sw, a, r, i, w);
  h->n = n, h->nx = nx, h->nroots = nroots, h->np = np, h->nb = nb;
  h->arg = (const casadi_real **)calloc(sa + 5, sizeof(casadi_real *));
  h->res = (casadi_real **)calloc(sr + 1, sizeof(casadi_real *));
  h->iw = (casadi_int *)calloc(si + 1, sizeof(casadi_int));
  h->w = (casadi_real *)calloc(sw + 1, sizeof(casadi_real));
  h->p = (double *)calloc(np + 1, sizeof(double));
  h->bounds = (double *)calloc(nb + 1, sizeof(double));
  h->rootinfo = (int *)calloc(nroots + 1, sizeof(int));
  if (SUNContext_Create(0, &h->ctx)) {
    bs_free(h);
    return NULL;
  }
  SUNContext_ClearErrHandlers(h->ctx);
  SUNContext_PushErrHandler(h->ctx, bs_error_handler, h);
  h->yy = N_VNew_Serial(n, h->ctx);
  h->yp = N_VNew_Serial(n, h->ctx);
  h->id = N_VNew_Serial(n, h->ctx);
  double *id = N_VGetArrayPointer(h->id);
  for (int k = 0; k < n; ++k) id[k] = k < nx ? 1.0 : 0.0;
  h->mem = IDACreate(h->ctx);
  int flag = IDAInit(h->mem, bs_residual_cb, 0.0, h->yy, h->yp);
  flag = flag || IDASStolerances(h->mem, rtol, atol);
  flag = flag || IDASetUserData(h->mem, h);
  h->A = SUNDenseMatrix(n, n, h->ctx);
  h->LS = SUNLinSol_Dense(h->yy, h->A, h->ctx);
  flag = flag || IDASetLinearSolver(h->mem, h->LS, h->A);
  flag = flag || IDASetJacFn(h->mem, bs_jacobian_cb);
  flag = flag || IDASetId(h->mem, h->id);
  /* The algebraic variables stay out of the error test (they are re-solved exactly at
     the output points); the Newton iteration still solves them at every step. */
  if (nx < n) flag = flag || IDASetSuppressAlg(h->mem, 1);
  flag = flag || IDASetMaxNumSteps(h->mem, max_steps);
  if (max_step > 0) flag = flag || IDASetMaxStep(h->mem, max_step);
  /* A first step that does not depend on the first output time: the steps, and so the
     results, are the same whatever the output grid. */
  if (first_step > 0) flag = flag || IDASetInitStep(h->mem, first_step);
  if (nroots > 0) flag = flag || IDARootInit(h->mem, nroots, bs_roots_cb);
  if (flag) {
    bs_free(h);
    return NULL;
  }
  return h;
}

void bs_free(void *ptr) {
  bs_handle *h = (bs_handle *)ptr;
  if (!h) return;
  if (h->mem) IDAFree(&h->mem);
  if (h->LS) SUNLinSolFree(h->LS);
  if (h->A) SUNMatDestroy(h->A);
  if (h->yy) N_VDestroy(h->yy);
  if (h->yp) N_VDestroy(h->yp);
  if (h->id) N_VDestroy(h->id);
  if (h->ctx) SUNContext_Free(&h->ctx);
  free(h->arg), free(h->res), free(h->iw), free(h->w), free(h->p), free(h->bounds);
  free(h->rootinfo);
  free(h);
}

void bs_set(void *ptr, const double *p, const double *bounds) {
  bs_handle *h = (bs_handle *)ptr;
  memcpy(h->p, p, sizeof(double) * h->np);
  if (h->nb) memcpy(h->bounds, bounds, sizeof(double) * h->nb);
}

/* The counters since the last (re)start: steps, residuals, Jacobians, test failures. */
static void bs_now(bs_handle *h, long *v) {
  v[0] = v[1] = v[2] = v[3] = v[4] = 0;
  IDAGetNumSteps(h->mem, &v[0]);
  IDAGetNumResEvals(h->mem, &v[1]);
  IDAGetNumJacEvals(h->mem, &v[2]);
  IDAGetNumErrTestFails(h->mem, &v[3]);
  IDAGetNumNonlinSolvConvFails(h->mem, &v[4]);
}

static void bs_count(bs_handle *h) {
  long v[5];
  bs_now(h, v);
  for (int k = 0; k < 5; ++k) h->counts[k] += v[k];
}

int bs_start(void *ptr, double t0, const double *y0, const double *yp0) {
  bs_handle *h = (bs_handle *)ptr;
  if (h->started && h->solved) bs_count(h); /* the counters restart with IDAReInit */
  h->solved = 0;
  memcpy(N_VGetArrayPointer(h->yy), y0, sizeof(double) * h->n);
  memcpy(N_VGetArrayPointer(h->yp), yp0, sizeof(double) * h->n);
  h->message[0] = 0;
  h->started = 1;
  return IDAReInit(h->mem, t0, h->yy, h->yp);
}

/* Counters since the last start, added to those of earlier starts (not reset). */
void bs_counts(void *ptr, long *out) {
  bs_handle *h = (bs_handle *)ptr;
  long v[5];
  bs_now(h, v);
  for (int k = 0; k < 5; ++k) out[k] = h->counts[k] + v[k];
}

void bs_reset_counts(void *ptr) {
  bs_handle *h = (bs_handle *)ptr;
  long v[5];
  bs_now(h, v);
  for (int k = 0; k < 5; ++k) h->counts[k] = -v[k];
}

const char *bs_message(void *ptr) { return ((bs_handle *)ptr)->message; }

/* Integrate through targets[0..ntargets) without passing tstop.
 *
 * Each reached target's y goes to Y (n values per target, *nreached of them). Each root
 * found on the way goes to root_t / root_y / root_info (up to max_roots). Returns
 *   0  every target reached;
 *   2  a root of one of the first nmodes functions (a switch): t_out, y_out, yp_out;
 *   3  the root buffer is full (call again from *nreached after taking them);
 *   4  more than flood roots within one output interval (the solver is crawling);
 *   5  max_steps steps without reaching the next target (IDA_TOO_MUCH_WORK): t_out,
 *      y_out, yp_out; the session stays valid, so the caller checks its work guards
 *      and calls again to go on from there;
 *  <0  IDA's error flag (t_out, y_out: where it stopped; bs_message says why).
 */
int bs_advance(void *ptr, int ntargets, const double *targets, double tstop, int nmodes,
               double *Y, int *nreached, int max_roots, double *root_t, double *root_y,
               int *root_info, int *nfound, int flood, double *t_out, double *y_out,
               double *yp_out) {
  bs_handle *h = (bs_handle *)ptr;
  int n = h->n, k = 0, found = 0, here = 0, flag = 0;
  double tret = 0.0;
  *nreached = 0;
  *nfound = 0;
  h->solved = 1;
  IDASetStopTime(h->mem, tstop);
  while (k < ntargets) {
    flag = IDASolve(h->mem, targets[k], &tret, h->yy, h->yp, IDA_NORMAL);
    if (flag == IDA_TOO_MUCH_WORK) {
      flag = 5; /* resumable: the next IDASolve goes on from tret */
      break;
    }
    if (flag < 0) break;
    if (flag == IDA_ROOT_RETURN) {
      IDAGetRootInfo(h->mem, h->rootinfo);
      root_t[found] = tret;
      memcpy(root_y + (size_t)found * n, N_VGetArrayPointer(h->yy), sizeof(double) * n);
      memcpy(root_info + (size_t)found * h->nroots, h->rootinfo, sizeof(int) * h->nroots);
      ++found;
      ++here;
      int sw = 0;
      for (int j = 0; j < nmodes; ++j) sw |= h->rootinfo[j] != 0;
      if (sw) {
        flag = 2;
        break;
      }
      if (here > flood) {
        flag = 4;
        break;
      }
      if (found >= max_roots) {
        flag = 3;
        break;
      }
      continue;
    }
    memcpy(Y + (size_t)k * n, N_VGetArrayPointer(h->yy), sizeof(double) * n);
    ++k;
    here = 0;
    flag = 0;
  }
  IDAClearStopTime(h->mem);
  *nreached = k;
  *nfound = found;
  *t_out = tret;
  memcpy(y_out, N_VGetArrayPointer(h->yy), sizeof(double) * n);
  memcpy(yp_out, N_VGetArrayPointer(h->yp), sizeof(double) * n);
  return flag;
}
