/* main.c -- a C-only consumer of the generated five-bar models, the way a controller uses them.
 * This is the test harness; the example to copy into a controller is examples/c/ (docs/embedding.md).
 *
 * Includes both generated headers and is linked with both models' generated .c files into one
 * program, so any symbol the two prefixes fail to keep apart breaks the link. Calls every public
 * function of both models with work arrays this program owns (stack arrays of exactly
 * <P>_WORK_SIZE doubles, filled with NaN before every call: the functions must not read work they
 * did not write), compares results at known states with the values the Python API computed
 * (expected.h, written by tests/codegen/test_c_consumer.py), and checks the error paths: NULL pointers,
 * non-finite inputs, no assembly, inconsistent accelerations, a singular configuration, batch
 * failures, and that outputs are left untouched whenever a call fails. Then runs the simulator
 * (<p>_simulate with options from <p>_sim_options_default and work of <P>_SIMULATE_WORK_SIZE
 * doubles): recorded rows against Python's Mechanism.simulate, the tree-state SCDD with Baumgarte
 * against the L-D'A run, resuming, bad arguments and a run that stops part way.
 *
 * Prints one line per check ("PASS ..." / "FAIL ...") and exits 1 if any check failed.
 * Build: gcc -std=c99 -I<dir of expected.h> -Igenerated/fivebar -Igenerated/fivebar_elastic
 *        tests/c/main.c generated/fivebar/\*.c generated/fivebar_elastic/\*.c -lm
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fivebar.h"
#include "fivebar_elastic.h"

#include "expected.h"

#ifndef RTOL /* against the Python values: -DRTOL=0 when built with the cffi build's flags (the same code) */
#define RTOL 1e-12 /* the same C under other flags (-O0 with sanitizers: other contraction, no FMA) */
#endif
#define SELF_RTOL 1e-9  /* self-consistency: lda vs scdd, inverse(forward(tau)) vs tau */
#define SENTINEL 1234.5678
#define MAXN 64   /* longer than any single-state array of either model */
#define NBATCH 3  /* longest batch used below */
#define NOT_SET ((size_t)-1)

static int n_checks = 0;
static int n_failed = 0;

/* One line per check. */
static void report(int ok, const char *model, const char *what, const char *detail) {
  ++n_checks;
  if (!ok) ++n_failed;
  printf("%s %s: %s%s%s\n", ok ? "PASS" : "FAIL", model, what, detail[0] ? " -- " : "", detail);
}


static void fill(double *x, size_t n, double v) {
  size_t i;
  for (i = 0; i < n; ++i) x[i] = v;
}

static int untouched(const double *x, size_t n) {
  size_t i;
  for (i = 0; i < n; ++i) {
    if (!(x[i] == SENTINEL)) return 0;
  }
  return 1;
}

/* ---------------------------------------------------------------------------------------------
 * The two models behind one table of function pointers, so every check runs on both. */

typedef int (*assemble_fn)(const double *, const double *, double *, double *, double *);
typedef int (*assemble_batch_fn)(size_t, const double *, const double *, double *, double *, double *, size_t *);
typedef int (*forward_fn)(const double *, const double *, const double *, const double *, double *, double *,
                          double *);
typedef int (*forward_batch_fn)(size_t, const double *, const double *, const double *, const double *, double *,
                                double *, double *, size_t *);
typedef int (*inverse_fn)(const double *, const double *, const double *, const double *, double *, double *,
                          double *);
typedef int (*inverse_batch_fn)(size_t, const double *, const double *, const double *, const double *, double *,
                                double *, double *, size_t *);
typedef int (*q_out_fn)(const double *, double *, double *);
typedef int (*q_out_batch_fn)(size_t, const double *, double *, double *, size_t *);
typedef int (*energy_fn)(const double *, const double *, double *, double *);
typedef int (*energy_batch_fn)(size_t, const double *, const double *, double *, double *, size_t *);

typedef struct {
  const double *q_ind, *dq_ind, *q_ind_b, *dq_ind_b, *tau, *f_ext, *tau_b, *f_ext_b;
  const double *q, *dq, *q_b, *dq_b;
  const double *ddq[2], *fcut[2], *ddq_nof[2], *batch_ddq[2], *batch_fcut[2];
  const double *tau_inv, *tau_inv_b, *residual, *residual_b;
  double residual_scale;
  const double *ddq_bad, *closure_err, *closure_err_b;
  double length_scale;
  const double *mc, *mc_b, *energy, *energy_b, *no_assembly_q_ind, *singular_q, *singular_q_ind;
  size_t work_size, py_work_size;
  const char *const *status_doc;
  int n_status;
} Expected;

/* The simulator behind a model-independent view: SimOpt has every field of <p>_sim_options, and
 * the adapters below (one pair per model) fill the model's own struct with <p>_sim_options_default,
 * copy the fields over and call <p>_simulate, so every check uses the real types and entry points. */
typedef struct {
  int method, state, integrator;
  double baumgarte[2];
  int project, lag, lag_max_iter;
  double lag_tol, lag_relax;
  int resume;
} SimOpt;

typedef int (*simulate_fn)(const SimOpt *, size_t, double, const double *, const double *, const double *, size_t,
                           const double *, size_t, double *, double *, double *, double *, double *, size_t *);

/* Recorded rows of one run as Python computed them (row-major), with per-coordinate scales. */
typedef struct {
  const double *q, *dq, *f, *q_scale, *dq_scale, *f_scale;
} Rows;

typedef struct {
  double dt, baumgarte[2];
  size_t n_steps, every, rows;
  Rows lda, scdd, lagged, imex, table, fail;
  const double *lagged_passes, *table_tau, *fail_tau;
  size_t fail_from, fail_every, fail_rows, fail_step;
  int fail_status;
  int noconv_passes, noconv_status;
  size_t noconv_step;
} SimExpected;

typedef struct {
  double *work; /* caller-owned, exactly work_len doubles */
  size_t work_len;
  size_t (*work_size)(void);
  void (*options_default)(SimOpt *);
  simulate_fn simulate;
  int lda, scdd, scdd_lagged, kkt, rk4, imex, independent, tree, lag_previous, lag_fixed_point, lag_newton;
  int err_argument, err_no_assembly, err_no_convergence;
  SimExpected x;
} Sim;

typedef struct {
  const char *name;
  size_t nq, ni, nu, nf, ne, ncut, nmc, work_len;
  double *work; /* caller-owned, exactly work_len doubles */
  int api_version;
  size_t (*work_size)(void);
  const char *(*status_string)(int);
  int ok, err_null, err_nonfinite_input, err_singular, err_no_assembly, err_closure;
  assemble_fn assemble;
  assemble_batch_fn assemble_batch;
  const char *method[2];
  forward_fn forward[2];
  forward_batch_fn forward_batch[2];
  inverse_fn inverse;
  inverse_batch_fn inverse_batch;
  q_out_fn closure_error, mass_matrix;
  q_out_batch_fn closure_error_batch, mass_matrix_batch;
  energy_fn energy;
  energy_batch_fn energy_batch;
  Expected e;
  Sim sim;
} Model;

/* The rigid model has no residual output; adapt its inverse to the common signature. */
static int fb_inverse(const double *q, const double *dq, const double *ddq, const double *f_ext, double *tau,
                      double *residual, double *work) {
  (void)residual;
  return fivebar_inverse(q, dq, ddq, f_ext, tau, work);
}

static int fb_inverse_batch(size_t n, const double *q, const double *dq, const double *ddq, const double *f_ext,
                            double *tau, double *residual, double *work, size_t *failed) {
  (void)residual;
  return fivebar_inverse_batch(n, q, dq, ddq, f_ext, tau, work, failed);
}

static void poison_work(const Model *m) { fill(m->work, m->work_len, NAN); }

/* SimOpt <-> <p>_sim_options, and <p>_simulate through SimOpt (opt NULL stays NULL). */
#define SIM_ADAPTERS(p)                                                                                         \
  static void p##_opt_default(SimOpt *o) {                                                                      \
    p##_sim_options opt;                                                                                        \
    p##_sim_options_default(&opt);                                                                              \
    o->method = opt.method, o->state = opt.state, o->integrator = opt.integrator;                              \
    o->baumgarte[0] = opt.baumgarte[0], o->baumgarte[1] = opt.baumgarte[1], o->project = opt.project;          \
    o->lag = opt.lag, o->lag_max_iter = opt.lag_max_iter, o->lag_tol = opt.lag_tol;                            \
    o->lag_relax = opt.lag_relax, o->resume = opt.resume;                                                      \
  }                                                                                                             \
  static int p##_run(const SimOpt *o, size_t n_steps, double dt, const double *q_ind0, const double *dq_ind0,   \
                     const double *tau, size_t n_tau, const double *f_ext, size_t record_every, double *q_out, \
                     double *dq_out, double *f_out, double *lag_out, double *work, size_t *failed_step) {      \
    p##_sim_options opt;                                                                                        \
    p##_sim_options_default(&opt);                                                                              \
    if (o) {                                                                                                    \
      opt.method = o->method, opt.state = o->state, opt.integrator = o->integrator;                            \
      opt.baumgarte[0] = o->baumgarte[0], opt.baumgarte[1] = o->baumgarte[1], opt.project = o->project;        \
      opt.lag = o->lag, opt.lag_max_iter = o->lag_max_iter, opt.lag_tol = o->lag_tol;                          \
      opt.lag_relax = o->lag_relax, opt.resume = o->resume;                                                    \
    }                                                                                                           \
    return p##_simulate(o ? &opt : NULL, n_steps, dt, q_ind0, dq_ind0, tau, n_tau, f_ext, record_every, q_out, \
                        dq_out, f_out, lag_out, work, failed_step);                                            \
  }

SIM_ADAPTERS(fivebar)
SIM_ADAPTERS(fivebar_elastic)

/* ---------------------------------------------------------------------------------------------
 * Comparisons. */

/* Elementwise |got - want| <= rtol * max(|want|, scale); scale > 0 only for values that are
 * round-off around zero (closure errors, elastic residual), compared on their physical scale. */
static void check_close(const Model *m, const char *what, const double *got, const double *want, size_t n,
                        double rtol, double scale) {
  char detail[160];
  size_t i, worst_i = 0;
  double worst = 0.0;
  int ok = 1;
  for (i = 0; i < n; ++i) {
    double ref = fmax(fabs(want[i]), scale);
    double err = fabs(got[i] - want[i]);
    double rel = ref > 0.0 ? err / ref : (err == 0.0 ? 0.0 : INFINITY);
    if (!(err <= rtol * ref)) ok = 0;
    if (!(rel <= worst)) { /* also catches NaN */
      worst = isnan(rel) ? INFINITY : rel;
      worst_i = i;
    }
  }
  if (ok) {
    snprintf(detail, sizeof detail, "n=%lu, max rel err %.2e (tol %.0e%s)", (unsigned long)n, worst, rtol,
             scale > 0.0 ? ", on a scale" : "");
  } else {
    snprintf(detail, sizeof detail, "n=%lu, worst [%lu]: got %.17g want %.17g, rel err %.2e > %.0e", (unsigned long)n,
             (unsigned long)worst_i, got[worst_i], want[worst_i], worst, rtol);
  }
  report(ok, m->name, what, detail);
}

static void check_status(const Model *m, const char *what, int got, int want) {
  char detail[200];
  snprintf(detail, sizeof detail, "status %d (%s)%s", got, m->status_string(got), got == want ? "" : ", expected ");
  if (got != want) {
    size_t len = strlen(detail);
    snprintf(detail + len, sizeof detail - len, "%d (%s)", want, m->status_string(want));
  }
  report(got == want, m->name, what, detail);
}

static void check_true(const Model *m, const char *what, int ok, const char *detail) {
  report(ok, m->name, what, detail);
}

/* ---------------------------------------------------------------------------------------------
 * A uniform view of the seven functions for the NULL / non-finite / untouched checks: state A
 * as inputs, one input element replaced by a bad value, one pointer argument replaced by NULL. */

enum { FN_ASSEMBLE, FN_LDA, FN_SCDD, FN_INVERSE, FN_CLOSURE, FN_MASS, FN_ENERGY, N_FN };

typedef struct {
  const char *name;
  int n_in, n_out;
  const char *in_name[4], *out_name[2];
  size_t in_size[4], out_size[2];
  const double *in_val[4];
  int in_optional[4], out_optional[2];
} FnSpec;

static FnSpec spec(const Model *m, int fn) {
  const Expected *e = &m->e;
  FnSpec s;
  memset(&s, 0, sizeof s);
  switch (fn) {
    case FN_ASSEMBLE:
      s.name = "assemble";
      s.n_in = 2, s.in_name[0] = "q_ind", s.in_name[1] = "dq_ind";
      s.in_size[0] = s.in_size[1] = m->ni, s.in_val[0] = e->q_ind, s.in_val[1] = e->dq_ind;
      s.n_out = 2, s.out_name[0] = "q", s.out_name[1] = "dq", s.out_size[0] = s.out_size[1] = m->nq;
      break;
    case FN_LDA:
    case FN_SCDD:
      s.name = fn == FN_LDA ? "forward_lda" : "forward_scdd";
      s.n_in = 4, s.in_name[0] = "q", s.in_name[1] = "dq", s.in_name[2] = "tau", s.in_name[3] = "f_ext";
      s.in_size[0] = s.in_size[1] = m->nq, s.in_size[2] = m->nu, s.in_size[3] = m->nf, s.in_optional[3] = 1;
      s.in_val[0] = e->q, s.in_val[1] = e->dq, s.in_val[2] = e->tau, s.in_val[3] = e->f_ext;
      s.n_out = 2, s.out_name[0] = "ddq", s.out_name[1] = "f_cut", s.out_size[0] = m->nq, s.out_size[1] = m->ncut;
      s.out_optional[1] = 1;
      break;
    case FN_INVERSE:
      s.name = "inverse";
      s.n_in = 4, s.in_name[0] = "q", s.in_name[1] = "dq", s.in_name[2] = "ddq", s.in_name[3] = "f_ext";
      s.in_size[0] = s.in_size[1] = s.in_size[2] = m->nq, s.in_size[3] = m->nf, s.in_optional[3] = 1;
      s.in_val[0] = e->q, s.in_val[1] = e->dq, s.in_val[2] = e->ddq[0], s.in_val[3] = e->f_ext;
      s.n_out = m->ne ? 2 : 1, s.out_name[0] = "tau", s.out_name[1] = "residual";
      s.out_size[0] = m->nu, s.out_size[1] = m->ne, s.out_optional[1] = 1;
      break;
    case FN_CLOSURE:
    case FN_MASS:
      s.name = fn == FN_CLOSURE ? "closure_error" : "mass_matrix";
      s.n_in = 1, s.in_name[0] = "q", s.in_size[0] = m->nq, s.in_val[0] = e->q;
      s.n_out = 1, s.out_name[0] = fn == FN_CLOSURE ? "err" : "Mc", s.out_size[0] = fn == FN_CLOSURE ? 1 : m->nmc;
      break;
    default: /* FN_ENERGY */
      s.name = "energy";
      s.n_in = 2, s.in_name[0] = "q", s.in_name[1] = "dq", s.in_size[0] = s.in_size[1] = m->nq;
      s.in_val[0] = e->q, s.in_val[1] = e->dq;
      s.n_out = 1, s.out_name[0] = "energy", s.out_size[0] = 2;
      break;
  }
  return s;
}

/* Pointer arguments in order: inputs, outputs, work. `null_arg` (or -1) is passed as NULL;
 * input `bad_in` (or -1) has element `bad_idx` replaced by `bad_val`. Outputs go to out[]. */
static int call(const Model *m, int fn, int null_arg, int bad_in, size_t bad_idx, double bad_val,
                double out[2][MAXN]) {
  FnSpec s = spec(m, fn);
  double in[4][MAXN];
  const double *pi[4];
  double *po[2], *pw = m->work;
  int k;
  for (k = 0; k < s.n_in; ++k) {
    memcpy(in[k], s.in_val[k], s.in_size[k] * sizeof(double));
    pi[k] = in[k];
  }
  for (k = s.n_in; k < 4; ++k) pi[k] = NULL;
  if (bad_in >= 0) in[bad_in][bad_idx] = bad_val;
  po[0] = out[0];
  po[1] = s.n_out > 1 ? out[1] : NULL;
  if (null_arg >= 0 && null_arg < s.n_in) pi[null_arg] = NULL;
  else if (null_arg >= s.n_in && null_arg < s.n_in + s.n_out) po[null_arg - s.n_in] = NULL;
  else if (null_arg == s.n_in + s.n_out) pw = NULL;
  poison_work(m);
  switch (fn) {
    case FN_ASSEMBLE: return m->assemble(pi[0], pi[1], po[0], po[1], pw);
    case FN_LDA: return m->forward[0](pi[0], pi[1], pi[2], pi[3], po[0], po[1], pw);
    case FN_SCDD: return m->forward[1](pi[0], pi[1], pi[2], pi[3], po[0], po[1], pw);
    case FN_INVERSE: return m->inverse(pi[0], pi[1], pi[2], pi[3], po[0], po[1], pw);
    case FN_CLOSURE: return m->closure_error(pi[0], po[0], pw);
    case FN_MASS: return m->mass_matrix(pi[0], po[0], pw);
    default: return m->energy(pi[0], pi[1], po[0], pw);
  }
}

static int outputs_untouched(const FnSpec *s, double out[2][MAXN]) {
  int k, ok = 1;
  for (k = 0; k < s->n_out; ++k) ok = ok && untouched(out[k], s->out_size[k]);
  return ok;
}

/* ---------------------------------------------------------------------------------------------
 * The checks. */

static void check_meta(const Model *m) {
  char what[96], detail[200];
  int k, ok;
  ok = m->work_size() == m->work_len && m->work_len == m->e.work_size;
  snprintf(detail, sizeof detail, "work_size() = %lu, macro %lu, committed %s.json %lu", (unsigned long)m->work_size(),
           (unsigned long)m->work_len, m->name, (unsigned long)m->e.work_size);
  check_true(m, "work_size", ok, detail);
  if (m->e.py_work_size != m->work_len) { /* not a failure: the values are compared below */
    printf("INFO %s: the Python build (today's generator) uses a work size of %lu, the committed C %lu: "
           "generated/ may be stale\n", m->name, (unsigned long)m->e.py_work_size, (unsigned long)m->work_len);
  }
  snprintf(detail, sizeof detail, "API_VERSION %d", m->api_version);
  check_true(m, "API_VERSION", m->api_version == 2, detail);
  for (k = 0; k < m->e.n_status; ++k) {
    const char *s = m->status_string(k);
    snprintf(what, sizeof what, "status_string(%d)", k);
    snprintf(detail, sizeof detail, "\"%s\"", s ? s : "(NULL)");
    check_true(m, what, s != NULL && strcmp(s, m->e.status_doc[k]) == 0, detail);
  }
  {
    const char *s = m->status_string(99), *t = m->status_string(-1);
    int distinct = s != NULL && t != NULL;
    for (k = 0; k < m->e.n_status && distinct; ++k) distinct = strcmp(s, m->e.status_doc[k]) != 0;
    snprintf(detail, sizeof detail, "99 -> \"%s\", -1 -> \"%s\"", s ? s : "(NULL)", t ? t : "(NULL)");
    check_true(m, "status_string(unknown)", distinct, detail);
  }
}

static void check_values(const Model *m) {
  const Expected *e = &m->e;
  double q[MAXN], dq[MAXN], a[MAXN], b[MAXN], c[MAXN], d[MAXN];
  char what[96];
  int st, k;
  size_t i, j;

  fill(q, MAXN, NAN), fill(dq, MAXN, NAN), poison_work(m);
  st = m->assemble(e->q_ind, e->dq_ind, q, dq, m->work);
  check_status(m, "assemble at state A", st, m->ok);
  check_close(m, "assemble q", q, e->q, m->nq, RTOL, 0.0);
  check_close(m, "assemble dq", dq, e->dq, m->nq, RTOL, 0.0);

  fill(a, MAXN, NAN), poison_work(m);
  st = m->closure_error(e->q, a, m->work);
  check_status(m, "closure_error at state A", st, m->ok);
  check_close(m, "closure_error err (scale l1)", a, e->closure_err, 1, RTOL, e->length_scale);
  check_true(m, "closure_error is round-off at an assembled state", a[0] >= 0.0 && a[0] <= 1e-14, "");

  for (k = 0; k < 2; ++k) {
    fill(a, MAXN, NAN), fill(b, MAXN, NAN), poison_work(m);
    st = m->forward[k](e->q, e->dq, e->tau, e->f_ext, a, b, m->work);
    snprintf(what, sizeof what, "forward_%s at state A", m->method[k]);
    check_status(m, what, st, m->ok);
    snprintf(what, sizeof what, "forward_%s ddq", m->method[k]);
    check_close(m, what, a, e->ddq[k], m->nq, RTOL, 0.0);
    snprintf(what, sizeof what, "forward_%s f_cut", m->method[k]);
    check_close(m, what, b, e->fcut[k], m->ncut, RTOL, 0.0);
    /* optional arguments: f_ext NULL means zero force, f_cut NULL means not wanted */
    fill(c, MAXN, NAN), poison_work(m);
    st = m->forward[k](e->q, e->dq, e->tau, NULL, c, NULL, m->work);
    snprintf(what, sizeof what, "forward_%s with f_ext = f_cut = NULL", m->method[k]);
    check_status(m, what, st, m->ok);
    snprintf(what, sizeof what, "forward_%s ddq without f_ext", m->method[k]);
    check_close(m, what, c, e->ddq_nof[k], m->nq, RTOL, 0.0);
  }
  check_close(m, "self-consistency: forward_scdd ddq vs forward_lda ddq (Python values)", e->ddq[1], e->ddq[0], m->nq,
              SELF_RTOL, 0.0);

  fill(a, MAXN, NAN), fill(b, MAXN, NAN), poison_work(m);
  st = m->inverse(e->q, e->dq, e->ddq[0], e->f_ext, a, m->ne ? b : NULL, m->work);
  check_status(m, "inverse at state A (ddq of forward_lda)", st, m->ok);
  check_close(m, "inverse tau", a, e->tau_inv, m->nu, RTOL, 0.0);
  check_close(m, "self-consistency: inverse(forward_lda(tau)) vs tau", a, e->tau, m->nu, SELF_RTOL, 0.0);
  if (m->ne) {
    check_close(m, "inverse residual (scale c*|qe|)", b, e->residual, m->ne, RTOL, e->residual_scale);
    fill(c, MAXN, NAN), poison_work(m);
    st = m->inverse(e->q, e->dq, e->ddq[0], e->f_ext, c, NULL, m->work);
    check_status(m, "inverse with residual = NULL", st, m->ok);
    check_close(m, "inverse tau with residual = NULL", c, e->tau_inv, m->nu, RTOL, 0.0);
  }
  fill(c, MAXN, NAN), poison_work(m);
  st = m->inverse(e->q, e->dq, e->ddq_nof[0], NULL, c, NULL, m->work);
  check_status(m, "inverse with f_ext = NULL", st, m->ok);
  check_close(m, "self-consistency: inverse(forward_lda(tau, no f_ext), no f_ext) vs tau", c, e->tau, m->nu,
              SELF_RTOL, 0.0);

  fill(a, MAXN, NAN), poison_work(m);
  st = m->mass_matrix(e->q, a, m->work);
  check_status(m, "mass_matrix at state A", st, m->ok);
  check_close(m, "mass_matrix Mc", a, e->mc, m->nmc, RTOL, 0.0);
  for (i = 0; i < m->ni; ++i) {
    for (j = 0; j < m->ni; ++j) d[j * m->ni + i] = a[i * m->ni + j];
  }
  check_close(m, "mass_matrix Mc symmetric", d, a, m->nmc, RTOL, 0.0);

  fill(a, MAXN, NAN), poison_work(m);
  st = m->energy(e->q, e->dq, a, m->work);
  check_status(m, "energy at state A", st, m->ok);
  check_close(m, "energy (kinetic, potential)", a, e->energy, 2, RTOL, 0.0);
}

static void stack2(double *dst, const double *x, const double *y, size_t n) {
  memcpy(dst, x, n * sizeof(double));
  memcpy(dst + n, y, n * sizeof(double));
}

/* Three states [A, bad, B] through forward_<k>_batch, with f_cut wanted or not (without it the
 * batch may run two states per kernel call). The bad state is A with a NaN rate or, for lda, the
 * singular configuration at rest. The batch must stop there and report state 1; state 0 is
 * written (equal to the single call), states 1 and 2 are left untouched. */
static void check_batch_failure(const Model *m, int k, int want_fcut, int singular) {
  const Expected *e = &m->e;
  const size_t nq = m->nq, nu = m->nu, nf = m->nf, nc = m->ncut;
  double q[NBATCH * MAXN], dq[NBATCH * MAXN], tau[NBATCH * MAXN], fe[NBATCH * MAXN];
  double a[NBATCH * MAXN], b[NBATCH * MAXN];
  char what[160], detail[96];
  size_t failed = NOT_SET;
  int st;
  memcpy(q, e->q, nq * sizeof(double)), memcpy(q + nq, singular ? e->singular_q : e->q, nq * sizeof(double));
  memcpy(q + 2 * nq, e->q_b, nq * sizeof(double));
  memcpy(dq, e->dq, nq * sizeof(double)), memcpy(dq + nq, e->dq, nq * sizeof(double));
  memcpy(dq + 2 * nq, e->dq_b, nq * sizeof(double));
  if (singular) fill(dq + nq, nq, 0.0);
  else dq[nq + 1] = NAN;
  memcpy(tau, e->tau, nu * sizeof(double)), memcpy(tau + nu, e->tau, nu * sizeof(double));
  memcpy(tau + 2 * nu, e->tau_b, nu * sizeof(double));
  memcpy(fe, e->f_ext, nf * sizeof(double)), memcpy(fe + nf, e->f_ext, nf * sizeof(double));
  memcpy(fe + 2 * nf, e->f_ext_b, nf * sizeof(double));
  fill(a, NBATCH * MAXN, SENTINEL), fill(b, NBATCH * MAXN, SENTINEL), poison_work(m);
  st = m->forward_batch[k](3, q, dq, tau, fe, a, want_fcut ? b : NULL, m->work, &failed);
  snprintf(what, sizeof what, "forward_%s_batch, %s in state 1 of 3, f_cut %s", m->method[k],
           singular ? "singular configuration" : "NaN", want_fcut ? "wanted" : "= NULL");
  check_status(m, what, st, singular ? m->err_singular : m->err_nonfinite_input);
  snprintf(detail, sizeof detail, "*failed = %ld", failed == NOT_SET ? -1L : (long)failed);
  snprintf(what, sizeof what, "forward_%s_batch (%s, f_cut %s) reports state 1", m->method[k],
           singular ? "singular" : "NaN", want_fcut ? "wanted" : "NULL");
  check_true(m, what, failed == 1, detail);
  snprintf(what, sizeof what, "forward_%s_batch (%s, f_cut %s) wrote state 0", m->method[k],
           singular ? "singular" : "NaN", want_fcut ? "wanted" : "NULL");
  check_close(m, what, a, e->ddq[k], nq, RTOL, 0.0);
  if (want_fcut) check_close(m, what, b, e->fcut[k], nc, RTOL, 0.0);
  snprintf(what, sizeof what, "forward_%s_batch (%s, f_cut %s) left states 1 and 2 untouched", m->method[k],
           singular ? "singular" : "NaN", want_fcut ? "wanted" : "NULL");
  check_true(m, what, untouched(a + nq, 2 * nq) && untouched(b + (want_fcut ? nc : 0), (want_fcut ? 2 : 3) * nc),
             "");
}

static void check_batches(const Model *m) {
  const Expected *e = &m->e;
  const size_t nq = m->nq, ni = m->ni, nu = m->nu, nf = m->nf;
  double qi[NBATCH * MAXN], dqi[NBATCH * MAXN], q[NBATCH * MAXN], dq[NBATCH * MAXN], tau[NBATCH * MAXN];
  double fe[NBATCH * MAXN], a[NBATCH * MAXN], b[NBATCH * MAXN], want[NBATCH * MAXN], ddq[NBATCH * MAXN];
  char what[96], detail[96];
  size_t failed;
  int st, k;

  stack2(qi, e->q_ind, e->q_ind_b, ni), stack2(dqi, e->dq_ind, e->dq_ind_b, ni);
  stack2(q, e->q, e->q_b, nq), stack2(dq, e->dq, e->dq_b, nq);
  stack2(tau, e->tau, e->tau_b, nu), stack2(fe, e->f_ext, e->f_ext_b, nf);

  fill(a, 2 * nq, NAN), fill(b, 2 * nq, NAN), poison_work(m), failed = NOT_SET;
  st = m->assemble_batch(2, qi, dqi, a, b, m->work, &failed);
  check_status(m, "assemble_batch (2 states)", st, m->ok);
  stack2(want, e->q, e->q_b, nq);
  check_close(m, "assemble_batch q", a, want, 2 * nq, RTOL, 0.0);
  stack2(want, e->dq, e->dq_b, nq);
  check_close(m, "assemble_batch dq", b, want, 2 * nq, RTOL, 0.0);

  for (k = 0; k < 2; ++k) {
    fill(a, 2 * nq, NAN), fill(b, 2 * m->ncut, NAN), poison_work(m);
    st = m->forward_batch[k](2, q, dq, tau, fe, a, b, m->work, &failed);
    snprintf(what, sizeof what, "forward_%s_batch (2 states)", m->method[k]);
    check_status(m, what, st, m->ok);
    snprintf(what, sizeof what, "forward_%s_batch ddq", m->method[k]);
    check_close(m, what, a, e->batch_ddq[k], 2 * nq, RTOL, 0.0);
    snprintf(what, sizeof what, "forward_%s_batch f_cut", m->method[k]);
    check_close(m, what, b, e->batch_fcut[k], 2 * m->ncut, RTOL, 0.0);
    snprintf(what, sizeof what, "forward_%s_batch row 0 equals forward_%s", m->method[k], m->method[k]);
    check_close(m, what, a, e->ddq[k], nq, RTOL, 0.0);
  }

  memcpy(ddq, e->batch_ddq[0], 2 * nq * sizeof(double));
  fill(a, 2 * nu, NAN), fill(b, 2 * m->ne + 1, NAN), poison_work(m);
  st = m->inverse_batch(2, q, dq, ddq, fe, a, m->ne ? b : NULL, m->work, &failed);
  check_status(m, "inverse_batch (2 states)", st, m->ok);
  stack2(want, e->tau_inv, e->tau_inv_b, nu);
  check_close(m, "inverse_batch tau", a, want, 2 * nu, RTOL, 0.0);
  if (m->ne) {
    stack2(want, e->residual, e->residual_b, m->ne);
    check_close(m, "inverse_batch residual (scale c*|qe|)", b, want, 2 * m->ne, RTOL, e->residual_scale);
  }

  fill(a, 2, NAN), poison_work(m);
  st = m->closure_error_batch(2, q, a, m->work, &failed);
  check_status(m, "closure_error_batch (2 states)", st, m->ok);
  stack2(want, e->closure_err, e->closure_err_b, 1);
  check_close(m, "closure_error_batch err (scale l1)", a, want, 2, RTOL, e->length_scale);

  fill(a, 2 * m->nmc, NAN), poison_work(m);
  st = m->mass_matrix_batch(2, q, a, m->work, &failed);
  check_status(m, "mass_matrix_batch (2 states)", st, m->ok);
  stack2(want, e->mc, e->mc_b, m->nmc);
  check_close(m, "mass_matrix_batch Mc", a, want, 2 * m->nmc, RTOL, 0.0);

  fill(a, 4, NAN), poison_work(m);
  st = m->energy_batch(2, q, dq, a, m->work, NULL);
  check_status(m, "energy_batch (2 states, failed = NULL)", st, m->ok);
  stack2(want, e->energy, e->energy_b, 2);
  check_close(m, "energy_batch energy", a, want, 4, RTOL, 0.0);

  /* n = 0: nothing to do, nothing written */
  fill(a, nq, SENTINEL), failed = NOT_SET;
  st = m->forward_batch[0](0, q, dq, tau, fe, a, NULL, m->work, &failed);
  check_status(m, "forward_lda_batch with n = 0", st, m->ok);
  check_true(m, "forward_lda_batch with n = 0 writes nothing", untouched(a, nq) && failed == NOT_SET, "");

  /* without f_cut the forward batches run two states per kernel call: odd and even counts */
  for (k = 0; k < 2; ++k) {
    size_t n;
    for (n = 2; n <= 3; ++n) {
      memcpy(q + 2 * nq, e->q, nq * sizeof(double)), memcpy(dq + 2 * nq, e->dq, nq * sizeof(double));
      memcpy(tau + 2 * nu, e->tau, nu * sizeof(double)), memcpy(fe + 2 * nf, e->f_ext, nf * sizeof(double));
      memcpy(want, e->batch_ddq[k], 2 * nq * sizeof(double)), memcpy(want + 2 * nq, e->ddq[k], nq * sizeof(double));
      fill(a, NBATCH * MAXN, NAN), poison_work(m);
      st = m->forward_batch[k](n, q, dq, tau, fe, a, NULL, m->work, &failed);
      snprintf(what, sizeof what, "forward_%s_batch (%lu states, f_cut = NULL)", m->method[k], (unsigned long)n);
      check_status(m, what, st, m->ok);
      snprintf(what, sizeof what, "forward_%s_batch ddq (%lu states, f_cut = NULL)", m->method[k], (unsigned long)n);
      check_close(m, what, a, want, n * nq, RTOL, 0.0);
    }
  }

  /* a failing state in the middle, with and without f_cut */
  for (k = 0; k < 2; ++k) {
    check_batch_failure(m, k, 1, 0);
    check_batch_failure(m, k, 0, 0);
  }
  check_batch_failure(m, 0, 1, 1);
  check_batch_failure(m, 0, 0, 1);
  memcpy(q + nq, e->q, nq * sizeof(double)), memcpy(dq + nq, e->dq, nq * sizeof(double));
  dq[nq + 1] = NAN;
  fill(a, NBATCH * MAXN, SENTINEL), poison_work(m);
  st = m->forward_batch[0](3, q, dq, tau, fe, a, NULL, m->work, NULL);
  check_status(m, "forward_lda_batch with NaN in state 1 of 3, failed = NULL", st, m->err_nonfinite_input);

  stack2(qi, e->q_ind, e->no_assembly_q_ind, ni), stack2(dqi, e->dq_ind, e->dq_ind_b, ni);
  fill(a, 2 * nq, SENTINEL), fill(b, 2 * nq, SENTINEL), poison_work(m), failed = NOT_SET;
  st = m->assemble_batch(2, qi, dqi, a, b, m->work, &failed);
  check_status(m, "assemble_batch with an unassemblable state 1", st, m->err_no_assembly);
  snprintf(detail, sizeof detail, "*failed = %ld", failed == NOT_SET ? -1L : (long)failed);
  check_true(m, "assemble_batch reports the failing state", failed == 1, detail);
  check_true(m, "assemble_batch left state 1 untouched", untouched(a + nq, nq) && untouched(b + nq, nq), "");

  /* required NULL pointer in a batch: reported for state 0 */
  fill(a, nq, SENTINEL), poison_work(m), failed = NOT_SET;
  st = m->mass_matrix_batch(1, e->q, NULL, m->work, &failed);
  check_status(m, "mass_matrix_batch with Mc = NULL", st, m->err_null);
  check_true(m, "mass_matrix_batch with Mc = NULL reports state 0", failed == 0, "");
  st = m->energy_batch(1, e->q, e->dq, a, NULL, &failed);
  check_status(m, "energy_batch with work = NULL", st, m->err_null);
  check_true(m, "energy_batch with work = NULL leaves energy untouched", untouched(a, 2), "");
}

static void check_null_and_nonfinite(const Model *m) {
  double out[2][MAXN];
  char what[128], detail[160];
  int fn, k, st;
  for (fn = 0; fn < N_FN; ++fn) {
    FnSpec s = spec(m, fn);
    int nargs = s.n_in + s.n_out + 1;
    /* NULL, one pointer argument at a time */
    for (k = 0; k < nargs; ++k) {
      const char *arg = k < s.n_in ? s.in_name[k] : k < s.n_in + s.n_out ? s.out_name[k - s.n_in] : "work";
      int optional = k < s.n_in ? s.in_optional[k] : k < s.n_in + s.n_out ? s.out_optional[k - s.n_in] : 0;
      fill(out[0], MAXN, SENTINEL), fill(out[1], MAXN, SENTINEL);
      st = call(m, fn, k, -1, 0, 0.0, out);
      snprintf(what, sizeof what, "%s with %s = NULL (%s)", s.name, arg, optional ? "optional" : "required");
      check_status(m, what, st, optional ? m->ok : m->err_null);
      if (!optional) {
        snprintf(what, sizeof what, "%s with %s = NULL leaves outputs untouched", s.name, arg);
        check_true(m, what, outputs_untouched(&s, out), "");
      }
    }
    /* NaN in each element of each input, +inf in the first and -inf in the last */
    for (k = 0; k < s.n_in; ++k) {
      size_t i, n = s.in_size[k];
      int all_status = 1, all_untouched = 1;
      detail[0] = '\0';
      for (i = 0; i < n + 2; ++i) {
        size_t idx = i < n ? i : i == n ? 0 : n - 1;
        double val = i < n ? NAN : i == n ? INFINITY : -INFINITY;
        fill(out[0], MAXN, SENTINEL), fill(out[1], MAXN, SENTINEL);
        st = call(m, fn, -1, k, idx, val, out);
        if (st != m->err_nonfinite_input) {
          size_t len = strlen(detail);
          all_status = 0;
          snprintf(detail + len, sizeof detail - len, "%s[%lu]=%g gives status %d; ", s.in_name[k],
                   (unsigned long)idx, val, st);
        }
        if (!outputs_untouched(&s, out)) all_untouched = 0;
      }
      snprintf(what, sizeof what, "%s with NaN/inf in %s (each of %lu elements)", s.name, s.in_name[k],
               (unsigned long)n);
      check_true(m, what, all_status, detail[0] ? detail : "status ERR_NONFINITE_INPUT");
      snprintf(what, sizeof what, "%s with NaN/inf in %s leaves outputs untouched", s.name, s.in_name[k]);
      check_true(m, what, all_untouched, "");
    }
  }
}

static void check_domain_errors(const Model *m) {
  const Expected *e = &m->e;
  double a[MAXN], b[MAXN], zero[MAXN];
  int st;
  fill(zero, MAXN, 0.0);

  fill(a, MAXN, SENTINEL), fill(b, MAXN, SENTINEL), poison_work(m);
  st = m->assemble(e->no_assembly_q_ind, e->dq_ind, a, b, m->work);
  check_status(m, "assemble with elbows >= 2*l2 apart", st, m->err_no_assembly);
  check_true(m, "assemble with no assembly leaves q, dq untouched", untouched(a, m->nq) && untouched(b, m->nq), "");

  fill(a, MAXN, SENTINEL), fill(b, MAXN, SENTINEL), poison_work(m);
  st = m->inverse(e->q, e->dq, e->ddq_bad, e->f_ext, a, m->ne ? b : NULL, m->work);
  check_status(m, "inverse with ddq violating the closure (ddq[qp_1] + 1)", st, m->err_closure);
  check_true(m, "inverse with ERR_CLOSURE leaves tau, residual untouched", untouched(a, m->nu) && untouched(b, m->ne),
             "");

  /* Both elbows at one point, both lower arms along one line (a type-II singularity): the
   * independent coordinates no longer determine the dependent ones, so every function that
   * projects onto them (inverts the dependent block of the closure Jacobian) must refuse. */
  fill(a, MAXN, SENTINEL), poison_work(m);
  st = m->closure_error(e->singular_q, a, m->work);
  check_status(m, "closure_error at the singular configuration", st, m->ok);
  check_true(m, "the singular configuration is closed", a[0] <= 1e-12, "");
  fill(a, MAXN, SENTINEL), fill(b, MAXN, SENTINEL), poison_work(m);
  st = m->assemble(e->singular_q_ind, e->dq_ind, a, b, m->work);
  check_status(m, "assemble with coincident elbows", st, m->err_singular);
  check_true(m, "assemble with ERR_SINGULAR leaves q, dq untouched", untouched(a, m->nq) && untouched(b, m->nq), "");
  fill(a, MAXN, SENTINEL), fill(b, MAXN, SENTINEL), poison_work(m);
  st = m->forward[0](e->singular_q, zero, e->tau, e->f_ext, a, b, m->work);
  check_status(m, "forward_lda at the singular configuration", st, m->err_singular);
  check_true(m, "forward_lda with ERR_SINGULAR leaves ddq, f_cut untouched", untouched(a, m->nq) && untouched(b, m->ncut),
             "");
  fill(a, MAXN, SENTINEL), poison_work(m);
  st = m->mass_matrix(e->singular_q, a, m->work);
  check_status(m, "mass_matrix at the singular configuration", st, m->err_singular);
  check_true(m, "mass_matrix with ERR_SINGULAR leaves Mc untouched", untouched(a, m->nmc), "");
  /* SCDD solves per chain and on the platform only; the constrained dynamics stays well posed
   * (the full closure Jacobian keeps full rank), so it must still give finite accelerations. */
  fill(a, MAXN, NAN), fill(b, MAXN, NAN), poison_work(m);
  st = m->forward[1](e->singular_q, zero, e->tau, e->f_ext, a, b, m->work);
  check_status(m, "forward_scdd at the singular configuration (no projection: well posed)", st, m->ok);
  {
    size_t i;
    int finite = 1;
    for (i = 0; i < m->nq; ++i) finite = finite && isfinite(a[i]);
    for (i = 0; i < m->ncut; ++i) finite = finite && isfinite(b[i]);
    check_true(m, "forward_scdd at the singular configuration writes finite ddq, f_cut", finite, "");
  }
  /* inverse projects with W, which inverts the dependent block of the closure Jacobian: it must
   * keep that solve's condition estimate and refuse here (it once returned OK with a
   * round-off-driven tau). */
  fill(a, MAXN, SENTINEL), fill(b, MAXN, SENTINEL), poison_work(m);
  st = m->inverse(e->singular_q, zero, zero, e->f_ext, a, m->ne ? b : NULL, m->work);
  {
    char detail[200];
    snprintf(detail, sizeof detail, "status %d (%s), tau = %.17g, %.17g; expected %d (the condition estimate of W)",
             st, m->status_string(st), a[0], a[1], m->err_singular);
    report(st == m->err_singular && untouched(a, m->nu) && untouched(b, m->ne), m->name,
              "inverse at the singular configuration gives ERR_SINGULAR", detail);
  }
}

/* ---------------------------------------------------------------------------------------------
 * The simulator: <p>_simulate with work of <P>_SIMULATE_WORK_SIZE doubles owned here. */

#define SIM_MAXROWS 24        /* more rows than any run below records (21), so overruns show */
#define SIM_MAXSTEPS 200      /* longest torque table */
#define SIM_METHOD_RTOL 1e-10 /* tree-state SCDD + Baumgarte (or lagged) vs L-D'A, on the run's scales */
#define SIM_LAG_TOL 1e-12     /* the Newton-closed lagged loop's last relative change: round-off */
#define SIM_CLOSURE_TOL 1e-12 /* m, closure error of the tree-state SCDD + Baumgarte rows */

typedef struct {
  double q[SIM_MAXROWS * MAXN], dq[SIM_MAXROWS * MAXN], f[SIM_MAXROWS * MAXN], lag[SIM_MAXROWS * 2];
  size_t failed;
  int status;
} SimOut;

static SimOut sim_a, sim_b, sim_c; /* static: a few of these are too large to want on the stack */

static void sim_clear(SimOut *o) {
  fill(o->q, SIM_MAXROWS * MAXN, SENTINEL), fill(o->dq, SIM_MAXROWS * MAXN, SENTINEL);
  fill(o->f, SIM_MAXROWS * MAXN, SENTINEL), fill(o->lag, SIM_MAXROWS * 2, SENTINEL);
  o->failed = NOT_SET;
  o->status = -1;
}

/* One call with every output set to SENTINEL first and, unless it resumes, the work poisoned with
 * NaN (the simulator must not read work it did not write). f_out and lag_out are passed when asked. */
static int sim_call(const Model *m, const SimOpt *o, size_t n, double dt, const double *q0, const double *dq0,
                    const double *tau, size_t n_tau, const double *f_ext, size_t every, SimOut *out, int want_f,
                    int want_lag) {
  sim_clear(out);
  if (!o || !o->resume) fill(m->sim.work, m->sim.work_len, NAN);
  out->status = m->sim.simulate(o, n, dt, q0, dq0, tau, n_tau, f_ext, every, out->q, out->dq, want_f ? out->f : NULL,
                                want_lag ? out->lag : NULL, m->sim.work, &out->failed);
  return out->status;
}

static int sim_untouched(const SimOut *o, size_t nq, size_t ncut, size_t from_row) {
  size_t n = SIM_MAXROWS - from_row;
  return untouched(o->q + from_row * nq, n * nq) && untouched(o->dq + from_row * nq, n * nq) &&
         untouched(o->f + from_row * ncut, n * ncut) && untouched(o->lag + from_row * 2, n * 2);
}

/* rows x n values, row-major: |got - want| <= rtol * max(|want|, scale[column]) elementwise. */
static void check_rows(const Model *m, const char *what, const double *got, const double *want, const double *scale,
                       size_t rows, size_t n, double rtol) {
  char detail[200];
  size_t i, worst_i = 0;
  double worst = 0.0;
  int ok = 1;
  for (i = 0; i < rows * n; ++i) {
    double ref = fmax(fabs(want[i]), scale[i % n]);
    double rel = fabs(got[i] - want[i]) / ref;
    if (!(rel <= rtol)) ok = 0;
    if (!(rel <= worst)) { /* also catches NaN */
      worst = isnan(rel) ? INFINITY : rel;
      worst_i = i;
    }
  }
  if (ok) {
    snprintf(detail, sizeof detail, "%lu rows x %lu, max rel err %.2e (tol %.0e, on the run's scales)",
             (unsigned long)rows, (unsigned long)n, worst, rtol);
  } else {
    snprintf(detail, sizeof detail, "row %lu col %lu: got %.17g want %.17g, rel err %.2e > %.0e",
             (unsigned long)(worst_i / n), (unsigned long)(worst_i % n), got[worst_i], want[worst_i], worst, rtol);
  }
  report(ok, m->name, what, detail);
}

/* q, dq (and f) rows of a run against Python's. */
static void check_run(const Model *m, const char *run, const SimOut *o, const Rows *want, size_t rows, int with_f) {
  char what[128];
  snprintf(what, sizeof what, "simulate %s: recorded q", run);
  check_rows(m, what, o->q, want->q, want->q_scale, rows, m->nq, RTOL);
  snprintf(what, sizeof what, "simulate %s: recorded dq", run);
  check_rows(m, what, o->dq, want->dq, want->dq_scale, rows, m->nq, RTOL);
  if (with_f) {
    snprintf(what, sizeof what, "simulate %s: recorded f_cut", run);
    check_rows(m, what, o->f, want->f, want->f_scale, rows, m->ncut, RTOL);
  }
}

static void sim_status(const Model *m, const char *what, const SimOut *o, int want) {
  check_status(m, what, o->status, want);
}

/* After a failure in step k (*failed_step): the rows recorded at steps before k are written (equal
 * to `want` when given), those at steps after k untouched. A row recorded at step k itself may be
 * either: the step can fail before or after recording its start state. */
static void check_failure_rows(const Model *m, const char *what, const SimOut *o, size_t every, const Rows *want,
                               int with_f) {
  char w[160], detail[96];
  size_t k = o->failed, written, first_untouched;
  snprintf(detail, sizeof detail, "*failed_step = %ld", o->failed == NOT_SET ? -1L : (long)o->failed);
  snprintf(w, sizeof w, "simulate, %s: *failed_step is set", what);
  check_true(m, w, o->failed != NOT_SET, detail);
  if (o->failed == NOT_SET) return;
  written = k == 0 ? 0 : (k - 1) / every + 1;
  first_untouched = k / every + 1;
  snprintf(w, sizeof w, "simulate, %s: rows after the failing step untouched", what);
  snprintf(detail, sizeof detail, "failed in step %lu, rows %lu.. untouched", (unsigned long)k,
           (unsigned long)first_untouched);
  check_true(m, w, first_untouched <= SIM_MAXROWS && sim_untouched(o, m->nq, m->ncut, first_untouched), detail);
  if (written && want) {
    snprintf(w, sizeof w, "%s, the %lu rows before the failing step", what, (unsigned long)written);
    check_run(m, w, o, want, written, with_f);
  }
}

/* Returns 0 when the expected runs do not fit the buffers here (the run checks are skipped). */
static int check_sim_meta(const Model *m) {
  const Sim *s = &m->sim;
  SimOpt o;
  char detail[240];
  int ok, fits;
  snprintf(detail, sizeof detail, "simulate_work_size() = %lu, SIMULATE_WORK_SIZE %lu", (unsigned long)s->work_size(),
           (unsigned long)s->work_len);
  check_true(m, "simulate_work_size", s->work_size() == s->work_len && s->work_len > m->work_len, detail);
  snprintf(detail, sizeof detail, "%lu steps, %lu rows (buffers: %d, %d)", (unsigned long)s->x.n_steps,
           (unsigned long)(s->x.n_steps / s->x.fail_every + 1), SIM_MAXSTEPS, SIM_MAXROWS);
  fits = s->x.n_steps <= SIM_MAXSTEPS && s->x.n_steps / s->x.fail_every + 1 < SIM_MAXROWS && s->x.rows < SIM_MAXROWS;
  check_true(m, "the expected runs fit this program's buffers", fits, detail);
  memset(&o, 0xff, sizeof o); /* the defaults must overwrite every field */
  s->options_default(&o);
  ok = o.method == s->lda && o.state == s->independent && o.integrator == s->rk4 && o.baumgarte[0] == 0.0 &&
       o.baumgarte[1] == 0.0 && o.project == 0 && o.lag == s->lag_newton && o.lag_max_iter == 50 &&
       o.lag_tol == 1e-12 && o.lag_relax == 0.5 && o.resume == 0;
  snprintf(detail, sizeof detail, "method %d state %d integrator %d baumgarte {%g, %g} project %d lag %d "
           "lag_max_iter %d lag_tol %g lag_relax %g resume %d", o.method, o.state, o.integrator, o.baumgarte[0],
           o.baumgarte[1], o.project, o.lag, o.lag_max_iter, o.lag_tol, o.lag_relax, o.resume);
  check_true(m, "sim_options_default gives the documented defaults", ok, detail);
  return fits;
}

static void check_sim_values(const Model *m) {
  const Sim *s = &m->sim;
  const SimExpected *x = &s->x;
  const Expected *e = &m->e;
  const size_t nq = m->nq, rows = x->rows;
  double zero[MAXN], err[SIM_MAXROWS], lda_q[SIM_MAXROWS * MAXN], lda_dq[SIM_MAXROWS * MAXN];
  SimOpt o;
  size_t i;
  int passes_ok, closed, zero_lag = 1;
  char detail[160];
  fill(zero, MAXN, 0.0);

  /* L-D'A, the defaults: independent state, RK4 */
  s->options_default(&o);
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, e->tau, 1, NULL, x->every, &sim_a, 1, 1);
  sim_status(m, "simulate lda (defaults) from state A at rest", &sim_a, m->ok);
  check_run(m, "lda", &sim_a, &x->lda, rows, 1);
  check_true(m, "simulate lda writes exactly n_steps / record_every + 1 rows", sim_untouched(&sim_a, nq, m->ncut, rows),
             "");
  for (i = 0; i < 2 * rows; ++i) zero_lag = zero_lag && sim_a.lag[i] == 0.0;
  check_true(m, "simulate lda: lag_out rows are (0, 0)", zero_lag && untouched(sim_a.lag + 2 * rows, 2), "");
  memcpy(lda_q, sim_a.q, rows * nq * sizeof(double)), memcpy(lda_dq, sim_a.dq, rows * nq * sizeof(double));

  /* SCDD on the tree state with Baumgarte: Python's run, and the L-D'A run (another method) */
  o.method = s->scdd, o.state = s->tree, o.baumgarte[0] = x->baumgarte[0], o.baumgarte[1] = x->baumgarte[1];
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, e->tau, 1, NULL, x->every, &sim_b, 0, 0);
  sim_status(m, "simulate scdd (tree state, Baumgarte)", &sim_b, m->ok);
  check_run(m, "scdd (tree, Baumgarte)", &sim_b, &x->scdd, rows, 0);
  check_rows(m, "simulate scdd (tree, Baumgarte) vs the lda run: q", sim_b.q, lda_q, x->lda.q_scale, rows, nq,
             SIM_METHOD_RTOL);
  check_rows(m, "simulate scdd (tree, Baumgarte) vs the lda run: dq", sim_b.dq, lda_dq, x->lda.dq_scale, rows, nq,
             SIM_METHOD_RTOL);
  check_rows(m, "simulate scdd (tree, Baumgarte) vs the lda run: final q", sim_b.q + (rows - 1) * nq,
             lda_q + (rows - 1) * nq, x->lda.q_scale, 1, nq, SIM_METHOD_RTOL);
  check_rows(m, "simulate scdd (tree, Baumgarte) vs the lda run: final dq", sim_b.dq + (rows - 1) * nq,
             lda_dq + (rows - 1) * nq, x->lda.dq_scale, 1, nq, SIM_METHOD_RTOL);
  fill(err, SIM_MAXROWS, NAN), poison_work(m);
  closed = m->closure_error_batch(rows, sim_b.q, err, m->work, NULL) == m->ok;
  {
    double worst = 0.0;
    size_t r;
    for (r = 0; r < rows; ++r) worst = err[r] > worst || isnan(err[r]) ? err[r] : worst;
    snprintf(detail, sizeof detail, "largest %.2e m (tol %.0e m)", worst, SIM_CLOSURE_TOL);
    check_true(m, "simulate scdd (tree, Baumgarte): rows stay on the closure", closed && worst <= SIM_CLOSURE_TOL,
               detail);
  }

  /* lagged SCDD, tree state, projection, loop closed by Newton: passes and last change in lag_out */
  s->options_default(&o);
  o.method = s->scdd_lagged, o.state = s->tree, o.project = 1, o.lag = s->lag_newton;
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, e->tau, 1, NULL, x->every, &sim_c, 0, 1);
  sim_status(m, "simulate scdd_lagged (tree, project, newton)", &sim_c, m->ok);
  check_run(m, "scdd_lagged (tree, project, newton)", &sim_c, &x->lagged, rows, 0);
  passes_ok = 1;
  for (i = 0; i < rows; ++i) passes_ok = passes_ok && sim_c.lag[2 * i] == x->lagged_passes[i];
  snprintf(detail, sizeof detail, "row 0: %g passes (Python %g)", sim_c.lag[0], x->lagged_passes[0]);
  check_true(m, "simulate scdd_lagged: lag_out passes per row as Python's", passes_ok, detail);
  passes_ok = 1;
  for (i = 0; i < rows; ++i) {
    passes_ok = passes_ok && sim_c.lag[2 * i + 1] >= 0.0 && sim_c.lag[2 * i + 1] <= SIM_LAG_TOL;
  }
  snprintf(detail, sizeof detail, "final row: %.2e (tol %.0e)", sim_c.lag[2 * rows - 1], SIM_LAG_TOL);
  check_true(m, "simulate scdd_lagged: lag_out last change is round-off", passes_ok, detail);
  check_rows(m, "simulate scdd_lagged (tree, project, newton) vs the lda run: q", sim_c.q, lda_q, x->lda.q_scale, rows,
             nq, SIM_METHOD_RTOL);
  check_rows(m, "simulate scdd_lagged (tree, project, newton) vs the lda run: dq", sim_c.dq, lda_dq, x->lda.dq_scale,
             rows, nq, SIM_METHOD_RTOL);

  /* IMEX Euler on the independent state */
  s->options_default(&o);
  o.integrator = s->imex;
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, e->tau, 1, NULL, x->every, &sim_a, 0, 0);
  sim_status(m, "simulate lda, IMEX Euler", &sim_a, m->ok);
  check_run(m, "lda, IMEX Euler", &sim_a, &x->imex, rows, 0);

  /* a torque table (one row per step) and an external force */
  s->options_default(&o);
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, x->table_tau, x->n_steps, e->f_ext, x->every, &sim_a, 1, 0);
  sim_status(m, "simulate lda with a torque table and f_ext", &sim_a, m->ok);
  check_run(m, "lda, torque table, f_ext", &sim_a, &x->table, rows, 1);

  /* no steps: one row, the assembled start */
  sim_call(m, &o, 0, x->dt, e->q_ind, zero, e->tau, 1, NULL, x->every, &sim_a, 1, 0);
  sim_status(m, "simulate with n_steps = 0", &sim_a, m->ok);
  check_run(m, "n_steps = 0 (row 0)", &sim_a, &x->lda, 1, 1);
  check_true(m, "simulate with n_steps = 0 writes one row", sim_untouched(&sim_a, nq, m->ncut, 1), "");

  /* failed_step is optional */
  sim_clear(&sim_b), fill(s->work, s->work_len, NAN);
  sim_b.status = s->simulate(&o, x->n_steps, x->dt, e->q_ind, zero, e->tau, 1, NULL, x->every, sim_b.q, sim_b.dq,
                             NULL, NULL, s->work, NULL);
  sim_status(m, "simulate with failed_step = NULL", &sim_b, m->ok);
  check_rows(m, "simulate with failed_step = NULL: q", sim_b.q, x->lda.q, x->lda.q_scale, rows, nq, RTOL);
}

/* One call of n steps equals n/2 steps then n/2 more with opt.resume = 1 in the same work array,
 * bit for bit: the state, the lagged loop's memory and (for a table) the torque rows carry over.
 * The chapter's lagged loop (previous lag) diverges on the elastic model from state A: the
 * simulator stops it in step 12 (the step no longer resolves the motion), so its case runs 8 steps,
 * a row every 2. */
static void check_sim_resume(const Model *m) {
  static const char *const name[5] = {"lda", "scdd (tree, Baumgarte)", "lda (torque table, f_ext)",
                                      "scdd_lagged (tree, project, newton)", "scdd_lagged (tree, previous lag)"};
  const Sim *s = &m->sim;
  const SimExpected *x = &s->x;
  const Expected *e = &m->e;
  const size_t nq = m->nq, nc = m->ncut;
  double zero[MAXN];
  char what[160];
  int cfg;
  fill(zero, MAXN, 0.0);
  for (cfg = 0; cfg < 5; ++cfg) {
    const int table = cfg == 2;
    const size_t n = cfg == 4 ? 8 : x->n_steps, every = cfg == 4 ? 2 : x->every, half = n / 2;
    const size_t rows = n / every + 1, hrows = half / every + 1;
    const double *tau = table ? x->table_tau : e->tau, *fe = table ? e->f_ext : NULL;
    SimOpt o;
    int same;
    s->options_default(&o);
    if (cfg == 1) o.method = s->scdd, o.state = s->tree, o.baumgarte[0] = x->baumgarte[0];
    if (cfg == 1) o.baumgarte[1] = x->baumgarte[1];
    if (cfg == 3) o.method = s->scdd_lagged, o.state = s->tree, o.project = 1, o.lag = s->lag_newton;
    if (cfg == 4) o.method = s->scdd_lagged, o.state = s->tree, o.lag = s->lag_previous;
    sim_call(m, &o, n, x->dt, e->q_ind, zero, tau, table ? n : 1, fe, every, &sim_a, 1, 1);
    sim_call(m, &o, half, x->dt, e->q_ind, zero, tau, table ? half : 1, fe, every, &sim_b, 1, 1);
    o.resume = 1;
    sim_call(m, &o, n - half, x->dt, NULL, NULL, table ? tau + half * m->nu : tau, table ? n - half : 1, fe, every,
             &sim_c, 1, 1);
    snprintf(what, sizeof what, "resume %s: one call, first half, second half (q_ind0 = dq_ind0 = NULL) all OK",
             name[cfg]);
    {
      char detail[96];
      snprintf(detail, sizeof detail, "statuses %d, %d, %d", sim_a.status, sim_b.status, sim_c.status);
      check_true(m, what, sim_a.status == m->ok && sim_b.status == m->ok && sim_c.status == m->ok, detail);
    }
    same = memcmp(sim_b.q, sim_a.q, hrows * nq * sizeof(double)) == 0 &&
           memcmp(sim_b.dq, sim_a.dq, hrows * nq * sizeof(double)) == 0;
    snprintf(what, sizeof what, "resume %s: the first half's rows are the one call's, bit for bit", name[cfg]);
    check_true(m, what, same, "");
    same = memcmp(sim_c.q + (hrows - 1) * nq, sim_a.q + (rows - 1) * nq, nq * sizeof(double)) == 0 &&
           memcmp(sim_c.dq + (hrows - 1) * nq, sim_a.dq + (rows - 1) * nq, nq * sizeof(double)) == 0 &&
           memcmp(sim_c.f + (hrows - 1) * nc, sim_a.f + (rows - 1) * nc, nc * sizeof(double)) == 0 &&
           memcmp(sim_c.lag + 2 * (hrows - 1), sim_a.lag + 2 * (rows - 1), 2 * sizeof(double)) == 0;
    snprintf(what, sizeof what, "resume %s: the final row equals the one call's, bit for bit", name[cfg]);
    check_true(m, what, same, "");
    same = memcmp(sim_c.q, sim_a.q + (hrows - 1) * nq, hrows * nq * sizeof(double)) == 0 &&
           memcmp(sim_c.dq, sim_a.dq + (hrows - 1) * nq, hrows * nq * sizeof(double)) == 0 &&
           memcmp(sim_c.f, sim_a.f + (hrows - 1) * nc, hrows * nc * sizeof(double)) == 0 &&
           memcmp(sim_c.lag, sim_a.lag + 2 * (hrows - 1), 2 * hrows * sizeof(double)) == 0;
    snprintf(what, sizeof what, "resume %s: every row of the second half (its row 0 repeats the first half's last)",
             name[cfg]);
    check_true(m, what, same && sim_untouched(&sim_c, nq, nc, hrows), "");
  }
}

/* The change bad-argument case k makes to the base call (L-D'A, a torque table of n_steps rows), or
 * NULL past the last case. */
static const char *bad_argument(const Sim *s, int k, SimOpt *o, double *dt, size_t *n_tau, size_t *every) {
  const double gain = s->x.baumgarte[0];
  switch (k) {
    case 0: *dt = 0.0; return "dt = 0";
    case 1: *dt = -*dt; return "dt < 0";
    case 2: *dt = NAN; return "dt = NaN";
    case 3: *dt = INFINITY; return "dt = inf";
    case 4: *every = 0; return "record_every = 0";
    case 5: *n_tau = 0; return "n_tau = 0";
    case 6: *n_tau = 2; return "n_tau = 2 (neither 1 nor n_steps)";
    case 7: *n_tau = s->x.n_steps - 1; return "n_tau = n_steps - 1";
    case 8: *n_tau = s->x.n_steps + 1; return "n_tau = n_steps + 1";
    case 9: o->method = -1; return "method = -1";
    case 10: o->method = s->kkt + 1; return "method one past METHOD_KKT, the last";
    case 11: o->state = -1; return "state = -1";
    case 12: o->state = s->tree + 1; return "state one past STATE_TREE";
    case 13: o->integrator = -1; return "integrator = -1";
    case 14: o->integrator = s->imex + 1; return "integrator one past INTEGRATOR_IMEX_EULER";
    case 15: o->method = s->scdd, o->state = s->tree, o->integrator = s->imex; return "IMEX Euler on the tree state";
    case 16: o->method = s->scdd, o->baumgarte[0] = o->baumgarte[1] = gain; return "baumgarte on the independent state";
    case 17: o->baumgarte[0] = o->baumgarte[1] = gain; return "baumgarte with lda";
    case 18: o->method = s->scdd, o->state = s->tree, o->baumgarte[0] = NAN; return "baumgarte alpha = NaN";
    case 19: o->method = s->scdd, o->state = s->tree, o->baumgarte[1] = INFINITY; return "baumgarte beta = inf";
    case 20: o->project = 1; return "project on the independent state";
    case 21: o->method = s->scdd_lagged, o->state = s->tree, o->lag = -1; return "lag = -1 (scdd_lagged)";
    case 22: o->method = s->scdd_lagged, o->state = s->tree, o->lag = s->lag_newton + 1; return "lag past LAG_NEWTON";
    case 23: o->method = s->scdd_lagged, o->state = s->tree, o->lag_max_iter = 0; return "lag_max_iter = 0";
    case 24: o->method = s->scdd_lagged, o->state = s->tree, o->lag_tol = -1.0; return "lag_tol < 0";
    case 25: o->method = s->scdd_lagged, o->state = s->tree, o->lag_tol = NAN; return "lag_tol = NaN";
    case 26: o->method = s->scdd_lagged, o->state = s->tree, o->lag_relax = 0.0; return "lag_relax = 0";
    case 27: o->method = s->scdd_lagged, o->state = s->tree, o->lag_relax = 2.5; return "lag_relax = 2.5";
    case 28: o->method = s->lda, o->state = s->tree; return "lda on the tree state (as Python refuses it)";
    default: return NULL;
  }
}

static void check_sim_errors(const Model *m) {
  const Sim *s = &m->sim;
  const SimExpected *x = &s->x;
  const Expected *e = &m->e;
  const size_t nq = m->nq, nc = m->ncut;
  double zero[MAXN], bad[MAXN], table[SIM_MAXSTEPS * MAXN];
  char what[160];
  const char *name;
  SimOpt o;
  int k;
  fill(zero, MAXN, 0.0);

  /* arguments out of range: ERR_ARGUMENT before anything is written */
  for (k = 0;; ++k) {
    double dt = x->dt;
    size_t n_tau = x->n_steps, every = x->every;
    s->options_default(&o);
    name = bad_argument(s, k, &o, &dt, &n_tau, &every);
    if (!name) break;
    sim_call(m, &o, x->n_steps, dt, e->q_ind, zero, x->table_tau, n_tau, NULL, every, &sim_a, 1, 1);
    snprintf(what, sizeof what, "simulate with %s", name);
    sim_status(m, what, &sim_a, s->err_argument);
    snprintf(what, sizeof what, "simulate with %s leaves every output untouched", name);
    check_true(m, what, sim_untouched(&sim_a, nq, nc, 0), "");
  }

  /* required pointers */
  s->options_default(&o);
  for (k = 0; k < 7; ++k) {
    static const char *const arg[7] = {"opt", "work", "q_out", "dq_out", "tau", "q_ind0", "dq_ind0"};
    sim_clear(&sim_a), fill(s->work, s->work_len, NAN);
    sim_a.status = s->simulate(k == 0 ? NULL : &o, x->n_steps, x->dt, k == 5 ? NULL : e->q_ind, k == 6 ? NULL : zero,
                               k == 4 ? NULL : e->tau, 1, NULL, x->every, k == 2 ? NULL : sim_a.q,
                               k == 3 ? NULL : sim_a.dq, sim_a.f, sim_a.lag, k == 1 ? NULL : s->work, &sim_a.failed);
    snprintf(what, sizeof what, "simulate with %s = NULL", arg[k]);
    sim_status(m, what, &sim_a, m->err_null);
    snprintf(what, sizeof what, "simulate with %s = NULL leaves every output untouched", arg[k]);
    check_true(m, what, sim_untouched(&sim_a, nq, nc, 0), "");
  }

  /* resuming without a state to resume from, or with other options than the state's */
  memset(s->work, 0, s->work_len * sizeof(double));
  o.resume = 1;
  sim_clear(&sim_a);
  sim_a.status = s->simulate(&o, x->n_steps, x->dt, NULL, NULL, e->tau, 1, NULL, x->every, sim_a.q, sim_a.dq,
                             sim_a.f, sim_a.lag, s->work, &sim_a.failed);
  sim_status(m, "simulate with resume = 1 on a zeroed work array", &sim_a, s->err_argument);
  check_true(m, "simulate resume on a zeroed work array leaves every output untouched",
             sim_untouched(&sim_a, nq, nc, 0), "");
  s->options_default(&o);
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, e->tau, 1, NULL, x->every, &sim_b, 0, 0); /* lda, independent */
  for (k = 0; k < 3; ++k) {
    static const char *const other[3] = {"scdd on the tree state", "scdd on the independent state",
                                         "lda with IMEX Euler"};
    s->options_default(&o);
    if (k == 0) o.method = s->scdd, o.state = s->tree;
    if (k == 1) o.method = s->scdd;
    if (k == 2) o.integrator = s->imex;
    o.resume = 1;
    sim_call(m, &o, x->n_steps, x->dt, NULL, NULL, e->tau, 1, NULL, x->every, &sim_a, 1, 1);
    snprintf(what, sizeof what, "simulate resuming an lda run as %s", other[k]);
    sim_status(m, what, &sim_a, s->err_argument);
    snprintf(what, sizeof what, "simulate resuming an lda run as %s leaves every output untouched", other[k]);
    check_true(m, what, sim_untouched(&sim_a, nq, nc, 0), "");
  }
  s->options_default(&o);
  o.resume = 1;
  sim_call(m, &o, x->n_steps, x->dt, NULL, NULL, e->tau, 1, NULL, x->every, &sim_a, 0, 0);
  sim_status(m, "simulate resuming with the right options after refused resumes", &sim_a, m->ok);
  check_true(m, "the refused resumes kept the state: row 0 is the last run's final row, bit for bit",
             memcmp(sim_a.q, sim_b.q + (x->rows - 1) * nq, nq * sizeof(double)) == 0 &&
             memcmp(sim_a.dq, sim_b.dq + (x->rows - 1) * nq, nq * sizeof(double)) == 0, "");

  /* non-finite inputs */
  s->options_default(&o);
  memcpy(table, x->table_tau, x->n_steps * m->nu * sizeof(double));
  table[x->fail_from * m->nu + 1] = NAN;
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, table, x->n_steps, e->f_ext, x->every, &sim_a, 1, 0);
  snprintf(what, sizeof what, "simulate with NaN in row %lu of the torque table", (unsigned long)x->fail_from);
  sim_status(m, what, &sim_a, m->err_nonfinite_input);
  check_failure_rows(m, "NaN in the torque table", &sim_a, x->every, &x->table, 1);
  memcpy(bad, e->tau, m->nu * sizeof(double));
  bad[0] = INFINITY;
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, bad, 1, NULL, x->every, &sim_a, 1, 1);
  sim_status(m, "simulate with a constant torque of +inf", &sim_a, m->err_nonfinite_input);
  check_true(m, "simulate with tau = inf leaves every output untouched", sim_untouched(&sim_a, nq, nc, 0), "");
  memcpy(bad, e->f_ext, m->nf * sizeof(double));
  bad[m->nf - 1] = NAN;
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, e->tau, 1, bad, x->every, &sim_a, 1, 1);
  sim_status(m, "simulate with NaN in f_ext", &sim_a, m->err_nonfinite_input);
  check_true(m, "simulate with NaN in f_ext leaves every output untouched", sim_untouched(&sim_a, nq, nc, 0), "");
  for (k = 0; k < 2; ++k) {
    memcpy(bad, k ? zero : e->q_ind, m->ni * sizeof(double));
    bad[m->ni - 1] = NAN;
    sim_call(m, &o, x->n_steps, x->dt, k ? e->q_ind : bad, k ? bad : zero, e->tau, 1, NULL, x->every, &sim_a, 1, 1);
    snprintf(what, sizeof what, "simulate with NaN in %s", k ? "dq_ind0" : "q_ind0");
    sim_status(m, what, &sim_a, m->err_nonfinite_input);
    snprintf(what, sizeof what, "simulate with NaN in %s: failed in step 0, every output untouched",
             k ? "dq_ind0" : "q_ind0");
    check_true(m, what, sim_a.failed == 0 && sim_untouched(&sim_a, nq, nc, 0), "");
  }
  sim_call(m, &o, x->n_steps, x->dt, e->no_assembly_q_ind, zero, e->tau, 1, NULL, x->every, &sim_a, 1, 1);
  sim_status(m, "simulate from a start that does not assemble", &sim_a, s->err_no_assembly);
  check_true(m, "simulate with no assembly at the start: failed in step 0, every output untouched",
             sim_a.failed == 0 && sim_untouched(&sim_a, nq, nc, 0), "");

  /* a run that stops part way: the torques fling the arms out of the workspace from step fail_from */
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, x->fail_tau, x->n_steps, NULL, x->fail_every, &sim_a, 1, 0);
  sim_status(m, "simulate flung part way: the status Python saw", &sim_a, x->fail_status);
  {
    char detail[96];
    snprintf(detail, sizeof detail, "*failed_step = %ld, Python's step %lu (%lu rows before it)",
             sim_a.failed == NOT_SET ? -1L : (long)sim_a.failed, (unsigned long)x->fail_step,
             (unsigned long)x->fail_rows);
    check_true(m, "simulate flung part way stops in Python's step", sim_a.failed == x->fail_step, detail);
  }
  check_failure_rows(m, "flung part way", &sim_a, x->fail_every, &x->fail, 1);

  /* the lagged loop closed by the plain fixed point with too few passes: ERR_NO_CONVERGENCE */
  s->options_default(&o);
  o.method = s->scdd_lagged, o.state = s->tree, o.lag = s->lag_fixed_point, o.lag_max_iter = x->noconv_passes;
  sim_call(m, &o, x->n_steps, x->dt, e->q_ind, zero, e->tau, 1, NULL, x->every, &sim_a, 1, 1);
  snprintf(what, sizeof what, "simulate scdd_lagged, fixed point with %d passes", x->noconv_passes);
  sim_status(m, what, &sim_a, s->err_no_convergence);
  {
    char detail[96];
    snprintf(detail, sizeof detail, "*failed_step = %ld, Python's step %lu",
             sim_a.failed == NOT_SET ? -1L : (long)sim_a.failed, (unsigned long)x->noconv_step);
    check_true(m, "simulate scdd_lagged, fixed point: stops in Python's step, with Python's status",
               sim_a.failed == x->noconv_step && x->noconv_status == s->err_no_convergence, detail);
  }
  check_failure_rows(m, "scdd_lagged not converging", &sim_a, x->every, NULL, 1);
  o.resume = 1;
  sim_call(m, &o, x->n_steps, x->dt, NULL, NULL, e->tau, 1, NULL, x->every, &sim_b, 1, 1);
  /* not in the header: the simulator clears its resume marker when a run fails */
  sim_status(m, "simulate resuming after a failed run (nothing to resume from)", &sim_b, s->err_argument);
  check_true(m, "simulate resuming after a failed run leaves every output untouched",
             sim_untouched(&sim_b, nq, nc, 0), "");
}

/* ---------------------------------------------------------------------------------------------
 * Both models, then one interleaved round that uses them side by side. */

static void run_all(const Model *m) {
  check_meta(m);
  check_values(m);
  check_batches(m);
  check_null_and_nonfinite(m);
  check_domain_errors(m);
  if (check_sim_meta(m)) {
    check_sim_values(m);
    check_sim_resume(m);
    check_sim_errors(m);
  }
}

static void check_interleaved(const Model *rigid, const Model *elastic) {
  double a[MAXN], b[MAXN];
  int st1, st2;
  fill(a, MAXN, NAN), fill(b, MAXN, NAN), poison_work(rigid), poison_work(elastic);
  st1 = fivebar_forward_scdd(rigid->e.q, rigid->e.dq, rigid->e.tau, rigid->e.f_ext, a, NULL, rigid->work);
  st2 = fivebar_elastic_forward_scdd(elastic->e.q, elastic->e.dq, elastic->e.tau, elastic->e.f_ext, b, NULL,
                                     elastic->work);
  report(st1 == FIVEBAR_OK && st2 == FIVEBAR_ELASTIC_OK, "both", "forward_scdd of both models back to back", "");
  check_close(rigid, "forward_scdd ddq after the elastic call", a, rigid->e.ddq[1], rigid->nq, RTOL, 0.0);
  check_close(elastic, "forward_scdd ddq after the rigid call", b, elastic->e.ddq[1], elastic->nq, RTOL, 0.0);
}

/* The expected runs of one model (prefix FB or FE in expected.h). */
#define ROWS(pre, key) \
  {pre##_SIM_##key##_Q, pre##_SIM_##key##_DQ, NULL, pre##_SIM_##key##_Q_SCALE, pre##_SIM_##key##_DQ_SCALE, NULL}
#define ROWS_F(pre, key)                                                                                         \
  {pre##_SIM_##key##_Q, pre##_SIM_##key##_DQ, pre##_SIM_##key##_F, pre##_SIM_##key##_Q_SCALE,                   \
   pre##_SIM_##key##_DQ_SCALE, pre##_SIM_##key##_F_SCALE}
#define SIM_EXPECTED(pre)                                                                                        \
  {pre##_SIM_DT[0], {pre##_SIM_BAUMGARTE[0], pre##_SIM_BAUMGARTE[1]}, pre##_SIM_STEPS, pre##_SIM_EVERY,          \
   pre##_SIM_ROWS, ROWS_F(pre, LDA), ROWS(pre, SCDD), ROWS(pre, LAGGED), ROWS(pre, IMEX), ROWS_F(pre, TABLE),   \
   ROWS_F(pre, FAIL), pre##_SIM_LAGGED_PASSES, pre##_SIM_TABLE, pre##_SIM_FAIL_TABLE, pre##_SIM_FAIL_FROM,       \
   pre##_SIM_FAIL_EVERY, pre##_SIM_FAIL_ROWS, pre##_SIM_FAIL_STEP, pre##_SIM_FAIL_STATUS, pre##_SIM_NOCONV_PASSES, \
   pre##_SIM_NOCONV_STATUS, pre##_SIM_NOCONV_STEP}

int main(void) {
  double fb_work[FIVEBAR_WORK_SIZE];
  double fe_work[FIVEBAR_ELASTIC_WORK_SIZE];
  double fb_sim_work[FIVEBAR_SIMULATE_WORK_SIZE];
  double fe_sim_work[FIVEBAR_ELASTIC_SIMULATE_WORK_SIZE];
  const SimExpected fb_x = SIM_EXPECTED(FB), fe_x = SIM_EXPECTED(FE);
  Model fb, fe;

  setvbuf(stdout, NULL, _IOLBF, 0); /* keep every line if a sanitizer aborts the program */
  memset(&fb, 0, sizeof fb);
  fb.name = "fivebar";
  fb.nq = FIVEBAR_NQ, fb.ni = FIVEBAR_NI, fb.nu = FIVEBAR_NU, fb.nf = FIVEBAR_NF, fb.ne = FIVEBAR_NE;
  fb.ncut = FIVEBAR_NCUT, fb.nmc = FIVEBAR_NI * FIVEBAR_NI;
  fb.work = fb_work, fb.work_len = FIVEBAR_WORK_SIZE, fb.api_version = FIVEBAR_API_VERSION;
  fb.work_size = fivebar_work_size, fb.status_string = fivebar_status_string;
  fb.ok = FIVEBAR_OK, fb.err_null = FIVEBAR_ERR_NULL, fb.err_nonfinite_input = FIVEBAR_ERR_NONFINITE_INPUT;
  fb.err_singular = FIVEBAR_ERR_SINGULAR, fb.err_no_assembly = FIVEBAR_ERR_NO_ASSEMBLY;
  fb.err_closure = FIVEBAR_ERR_CLOSURE;
  fb.assemble = fivebar_assemble, fb.assemble_batch = fivebar_assemble_batch;
  fb.method[0] = "lda", fb.forward[0] = fivebar_forward_lda, fb.forward_batch[0] = fivebar_forward_lda_batch;
  fb.method[1] = "scdd", fb.forward[1] = fivebar_forward_scdd, fb.forward_batch[1] = fivebar_forward_scdd_batch;
  fb.inverse = fb_inverse, fb.inverse_batch = fb_inverse_batch;
  fb.closure_error = fivebar_closure_error, fb.closure_error_batch = fivebar_closure_error_batch;
  fb.mass_matrix = fivebar_mass_matrix, fb.mass_matrix_batch = fivebar_mass_matrix_batch;
  fb.energy = fivebar_energy, fb.energy_batch = fivebar_energy_batch;
  fb.e.q_ind = FB_Q_IND, fb.e.dq_ind = FB_DQ_IND, fb.e.q_ind_b = FB_Q_IND_B, fb.e.dq_ind_b = FB_DQ_IND_B;
  fb.e.tau = FB_TAU, fb.e.f_ext = FB_F_EXT, fb.e.tau_b = FB_TAU_B, fb.e.f_ext_b = FB_F_EXT_B;
  fb.e.q = FB_Q, fb.e.dq = FB_DQ, fb.e.q_b = FB_Q_B, fb.e.dq_b = FB_DQ_B;
  fb.e.ddq[0] = FB_DDQ_LDA, fb.e.fcut[0] = FB_FCUT_LDA, fb.e.ddq_nof[0] = FB_DDQ_LDA_NOF;
  fb.e.batch_ddq[0] = FB_BATCH_DDQ_LDA, fb.e.batch_fcut[0] = FB_BATCH_FCUT_LDA;
  fb.e.ddq[1] = FB_DDQ_SCDD, fb.e.fcut[1] = FB_FCUT_SCDD, fb.e.ddq_nof[1] = FB_DDQ_SCDD_NOF;
  fb.e.batch_ddq[1] = FB_BATCH_DDQ_SCDD, fb.e.batch_fcut[1] = FB_BATCH_FCUT_SCDD;
  fb.e.tau_inv = FB_TAU_INV, fb.e.tau_inv_b = FB_TAU_INV_B;
  fb.e.ddq_bad = FB_DDQ_BAD, fb.e.closure_err = FB_CLOSURE_ERR, fb.e.closure_err_b = FB_CLOSURE_ERR_B;
  fb.e.length_scale = FB_LENGTH_SCALE[0];
  fb.e.mc = FB_MC, fb.e.mc_b = FB_MC_B, fb.e.energy = FB_ENERGY, fb.e.energy_b = FB_ENERGY_B;
  fb.e.no_assembly_q_ind = FB_NO_ASSEMBLY_Q_IND, fb.e.singular_q = FB_SINGULAR_Q;
  fb.e.singular_q_ind = FB_SINGULAR_Q_IND;
  fb.e.work_size = FB_WORK_SIZE, fb.e.py_work_size = FB_PY_WORK_SIZE, fb.e.status_doc = FB_STATUS_DOC;
  fb.e.n_status = (int)(sizeof FB_STATUS_DOC / sizeof FB_STATUS_DOC[0]);
  fb.sim.work = fb_sim_work, fb.sim.work_len = FIVEBAR_SIMULATE_WORK_SIZE;
  fb.sim.work_size = fivebar_simulate_work_size, fb.sim.options_default = fivebar_opt_default;
  fb.sim.simulate = fivebar_run;
  fb.sim.lda = FIVEBAR_METHOD_LDA, fb.sim.scdd = FIVEBAR_METHOD_SCDD, fb.sim.scdd_lagged = FIVEBAR_METHOD_SCDD_LAGGED;
  fb.sim.kkt = FIVEBAR_METHOD_KKT;
  fb.sim.rk4 = FIVEBAR_INTEGRATOR_RK4, fb.sim.imex = FIVEBAR_INTEGRATOR_IMEX_EULER;
  fb.sim.independent = FIVEBAR_STATE_INDEPENDENT, fb.sim.tree = FIVEBAR_STATE_TREE;
  fb.sim.lag_previous = FIVEBAR_LAG_PREVIOUS, fb.sim.lag_fixed_point = FIVEBAR_LAG_FIXED_POINT;
  fb.sim.lag_newton = FIVEBAR_LAG_NEWTON;
  fb.sim.err_argument = FIVEBAR_ERR_ARGUMENT, fb.sim.err_no_assembly = FIVEBAR_ERR_NO_ASSEMBLY;
  fb.sim.err_no_convergence = FIVEBAR_ERR_NO_CONVERGENCE;
  fb.sim.x = fb_x;

  memset(&fe, 0, sizeof fe);
  fe.name = "fivebar_elastic";
  fe.nq = FIVEBAR_ELASTIC_NQ, fe.ni = FIVEBAR_ELASTIC_NI, fe.nu = FIVEBAR_ELASTIC_NU, fe.nf = FIVEBAR_ELASTIC_NF;
  fe.ne = FIVEBAR_ELASTIC_NE, fe.ncut = FIVEBAR_ELASTIC_NCUT, fe.nmc = FIVEBAR_ELASTIC_NI * FIVEBAR_ELASTIC_NI;
  fe.work = fe_work, fe.work_len = FIVEBAR_ELASTIC_WORK_SIZE, fe.api_version = FIVEBAR_ELASTIC_API_VERSION;
  fe.work_size = fivebar_elastic_work_size, fe.status_string = fivebar_elastic_status_string;
  fe.ok = FIVEBAR_ELASTIC_OK, fe.err_null = FIVEBAR_ELASTIC_ERR_NULL;
  fe.err_nonfinite_input = FIVEBAR_ELASTIC_ERR_NONFINITE_INPUT, fe.err_singular = FIVEBAR_ELASTIC_ERR_SINGULAR;
  fe.err_no_assembly = FIVEBAR_ELASTIC_ERR_NO_ASSEMBLY, fe.err_closure = FIVEBAR_ELASTIC_ERR_CLOSURE;
  fe.assemble = fivebar_elastic_assemble, fe.assemble_batch = fivebar_elastic_assemble_batch;
  fe.method[0] = "lda", fe.forward[0] = fivebar_elastic_forward_lda;
  fe.forward_batch[0] = fivebar_elastic_forward_lda_batch;
  fe.method[1] = "scdd", fe.forward[1] = fivebar_elastic_forward_scdd;
  fe.forward_batch[1] = fivebar_elastic_forward_scdd_batch;
  fe.inverse = fivebar_elastic_inverse, fe.inverse_batch = fivebar_elastic_inverse_batch;
  fe.closure_error = fivebar_elastic_closure_error, fe.closure_error_batch = fivebar_elastic_closure_error_batch;
  fe.mass_matrix = fivebar_elastic_mass_matrix, fe.mass_matrix_batch = fivebar_elastic_mass_matrix_batch;
  fe.energy = fivebar_elastic_energy, fe.energy_batch = fivebar_elastic_energy_batch;
  fe.e.q_ind = FE_Q_IND, fe.e.dq_ind = FE_DQ_IND, fe.e.q_ind_b = FE_Q_IND_B, fe.e.dq_ind_b = FE_DQ_IND_B;
  fe.e.tau = FE_TAU, fe.e.f_ext = FE_F_EXT, fe.e.tau_b = FE_TAU_B, fe.e.f_ext_b = FE_F_EXT_B;
  fe.e.q = FE_Q, fe.e.dq = FE_DQ, fe.e.q_b = FE_Q_B, fe.e.dq_b = FE_DQ_B;
  fe.e.ddq[0] = FE_DDQ_LDA, fe.e.fcut[0] = FE_FCUT_LDA, fe.e.ddq_nof[0] = FE_DDQ_LDA_NOF;
  fe.e.batch_ddq[0] = FE_BATCH_DDQ_LDA, fe.e.batch_fcut[0] = FE_BATCH_FCUT_LDA;
  fe.e.ddq[1] = FE_DDQ_SCDD, fe.e.fcut[1] = FE_FCUT_SCDD, fe.e.ddq_nof[1] = FE_DDQ_SCDD_NOF;
  fe.e.batch_ddq[1] = FE_BATCH_DDQ_SCDD, fe.e.batch_fcut[1] = FE_BATCH_FCUT_SCDD;
  fe.e.tau_inv = FE_TAU_INV, fe.e.tau_inv_b = FE_TAU_INV_B;
  fe.e.residual = FE_RESIDUAL, fe.e.residual_b = FE_RESIDUAL_B, fe.e.residual_scale = FE_RESIDUAL_SCALE[0];
  fe.e.ddq_bad = FE_DDQ_BAD, fe.e.closure_err = FE_CLOSURE_ERR, fe.e.closure_err_b = FE_CLOSURE_ERR_B;
  fe.e.length_scale = FE_LENGTH_SCALE[0];
  fe.e.mc = FE_MC, fe.e.mc_b = FE_MC_B, fe.e.energy = FE_ENERGY, fe.e.energy_b = FE_ENERGY_B;
  fe.e.no_assembly_q_ind = FE_NO_ASSEMBLY_Q_IND, fe.e.singular_q = FE_SINGULAR_Q;
  fe.e.singular_q_ind = FE_SINGULAR_Q_IND;
  fe.e.work_size = FE_WORK_SIZE, fe.e.py_work_size = FE_PY_WORK_SIZE, fe.e.status_doc = FE_STATUS_DOC;
  fe.e.n_status = (int)(sizeof FE_STATUS_DOC / sizeof FE_STATUS_DOC[0]);
  fe.sim.work = fe_sim_work, fe.sim.work_len = FIVEBAR_ELASTIC_SIMULATE_WORK_SIZE;
  fe.sim.work_size = fivebar_elastic_simulate_work_size, fe.sim.options_default = fivebar_elastic_opt_default;
  fe.sim.simulate = fivebar_elastic_run;
  fe.sim.lda = FIVEBAR_ELASTIC_METHOD_LDA, fe.sim.scdd = FIVEBAR_ELASTIC_METHOD_SCDD;
  fe.sim.scdd_lagged = FIVEBAR_ELASTIC_METHOD_SCDD_LAGGED;
  fe.sim.kkt = FIVEBAR_ELASTIC_METHOD_KKT;
  fe.sim.rk4 = FIVEBAR_ELASTIC_INTEGRATOR_RK4, fe.sim.imex = FIVEBAR_ELASTIC_INTEGRATOR_IMEX_EULER;
  fe.sim.independent = FIVEBAR_ELASTIC_STATE_INDEPENDENT, fe.sim.tree = FIVEBAR_ELASTIC_STATE_TREE;
  fe.sim.lag_previous = FIVEBAR_ELASTIC_LAG_PREVIOUS, fe.sim.lag_fixed_point = FIVEBAR_ELASTIC_LAG_FIXED_POINT;
  fe.sim.lag_newton = FIVEBAR_ELASTIC_LAG_NEWTON;
  fe.sim.err_argument = FIVEBAR_ELASTIC_ERR_ARGUMENT, fe.sim.err_no_assembly = FIVEBAR_ELASTIC_ERR_NO_ASSEMBLY;
  fe.sim.err_no_convergence = FIVEBAR_ELASTIC_ERR_NO_CONVERGENCE;
  fe.sim.x = fe_x;

  run_all(&fb);
  run_all(&fe);
  check_interleaved(&fb, &fe);

  if (n_failed) {
    printf("%d OF %d CHECKS FAILED\n", n_failed, n_checks);
    return 1;
  }
  printf("ALL CHECKS PASSED (%d)\n", n_checks);
  return 0;
}
