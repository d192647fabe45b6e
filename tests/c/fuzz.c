/* fuzz.c -- a libFuzzer harness for the generated C of one model (tests/test_fuzz_c.py builds and runs it).
 *
 * Compiled once per model and per target:
 *   model:  -DFUZZ_PREFIX=fivebar_elastic -DFUZZ_PREFIX_UPPER=FIVEBAR_ELASTIC
 *           (-DFUZZ_MODEL_HEADER='"fivebar_elastic.h"' optional: by default "<FUZZ_PREFIX>.h")
 *   target: exactly one of
 *     -DFUZZ_TARGET_FORWARD         every forward method: <p>_forward_lda, _scdd, _scdd_lagged, _scdd_stab
 *     -DFUZZ_TARGET_INVERSE         <p>_inverse
 *     -DFUZZ_TARGET_ASSEMBLE        <p>_assemble
 *     -DFUZZ_TARGET_FORWARD_BATCH, -DFUZZ_TARGET_INVERSE_BATCH, -DFUZZ_TARGET_ASSEMBLE_BATCH
 *                                   the same functions' _batch variants only (0 to 4 states)
 *   The three plain targets also call the _batch variant of each function when a control bit (below)
 *   asks for it, so a short run of them covers both. A model generated without one of the forward
 *   methods: -DFUZZ_NO_LDA, -DFUZZ_NO_SCDD, -DFUZZ_NO_SCDD_LAGGED, -DFUZZ_NO_SCDD_STAB.
 *
 * Input: the first 8*floor(size/8) bytes are doubles (native byte order), read state by state in the
 * order of the function's input arguments (q, dq, tau, f_ext, ddq_lagged/baumgarte for the forward
 * methods; q, dq, ddq, f_ext for inverse; q_ind, dq_ind for assemble), each function of the target
 * reading the stream from its start; missing doubles are 0. The leftover size % 8 bytes are control
 * bytes (missing ones are 0, so a plain input of doubles calls the single functions with every pointer):
 *   c[0] bit 0  f_ext = NULL                      bit 1  the optional output (f_cut, residual) = NULL
 *        bit 2  also call the _batch variant      bit 3  squash every input into (-8, 8) with fmod
 *        bit 4  chain: q, dq from <p>_assemble of the first NI values of q and dq; for inverse
 *               also ddq from a forward method with tau = the first NU values of ddq, so that
 *               the closure holds and the OK paths are reached
 *        bit 5  failed = NULL (batch)
 *        bits 6 and 7 both set and bit 7 of c[2] set: pass one required pointer as NULL (1 in 8 at random)
 *   c[1] the batch size n = (c[1] + 2) % 5 (0 to 4; 2 when absent)
 *   c[2] bits 0-6: which required pointer (input, output or work) is NULL, modulo their number
 *
 * Checks, each ending in abort() with the call's arguments printed (%a and raw bits) on stderr:
 *   - the status is one of the codes the header documents for that function;
 *   - a NULL required pointer gives <P>_ERR_NULL (and *failed = 0 for a batch), NULL only there;
 *   - <P>_ERR_NONFINITE_INPUT exactly when the failing state has a NaN or infinite input;
 *   - on <P>_OK every output double is finite; on any other status the output buffers are
 *     untouched: they are filled with a sentinel NaN bit pattern before the call and compared byte
 *     by byte after it; for _batch: *failed < n, the states before *failed are written and finite,
 *     those at and after it untouched (with failed = NULL the same prefix rule);
 *   - the inputs are unchanged (const);
 *   - the result does not depend on the work array's previous contents: every call is made twice,
 *     work first filled with NaN, then with a finite pattern, and the status, outputs and *failed
 *     must agree bit for bit (the functions must not read work they did not write);
 *   - passing the optional output (f_cut, residual) changes nothing else: without it the status and
 *     the required outputs are the same bit for bit (ERR_NONFINITE_OUTPUT may come from it alone);
 *   - a _batch call agrees with the single function called state by state: the same status,
 *     failing index and outputs (bit for bit; -DFUZZ_BATCH_RTOL=1e-12 to allow rounding);
 *   - AddressSanitizer: work is malloc'ed with exactly <P>_WORK_SIZE doubles and every input and
 *     output array with exactly its documented size, so any overrun is reported;
 *     UndefinedBehaviorSanitizer with -fno-sanitize-recover=undefined stops on undefined behaviour;
 *   - <p>_work_size() returns <P>_WORK_SIZE.
 * -DFUZZ_STATS prints at exit how often each function returned each status (which paths a run reached).
 *
 * Build and run by hand (from the repository root; clang 14: apt-get install clang-14 libclang-rt-14-dev):
 *   M=fivebar_elastic; U=FIVEBAR_ELASTIC; T=FORWARD
 *   SAN="-fsanitize=address,undefined -fno-sanitize-recover=undefined -g -O1 -std=c99"
 *   mkdir -p /tmp/fz/obj /tmp/fz/corpus
 *   for f in generated/$M/[a-z]*.c; do
 *     clang-14 $SAN -fsanitize=fuzzer-no-link -Igenerated/$M -c $f -o /tmp/fz/obj/$(basename $f .c).o; done
 *   clang-14 $SAN -fsanitize=fuzzer -Igenerated/$M -DFUZZ_PREFIX=$M -DFUZZ_PREFIX_UPPER=$U -DFUZZ_TARGET_$T \
 *     tests/c/fuzz.c /tmp/fz/obj/[a-z]*.o -lm -o /tmp/fz/fuzz_${M}_$T
 *   /tmp/fz/fuzz_${M}_$T -max_total_time=60 -seed=1 -print_final_stats=1 -artifact_prefix=/tmp/fz/ /tmp/fz/corpus
 * A crash leaves /tmp/fz/crash-<sha1>; re-run the binary on that file alone to see the report again.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if !defined(FUZZ_PREFIX) || !defined(FUZZ_PREFIX_UPPER)
#error "compile with -DFUZZ_PREFIX=<model> -DFUZZ_PREFIX_UPPER=<MODEL>, e.g. fivebar_elastic and FIVEBAR_ELASTIC"
#endif

#define FUZZ_STR_(x) #x
#define FUZZ_STR(x) FUZZ_STR_(x)
#ifndef FUZZ_MODEL_HEADER
#define FUZZ_MODEL_HEADER FUZZ_STR(FUZZ_PREFIX.h)
#endif
#include FUZZ_MODEL_HEADER

#define FUZZ_CAT_(a, b) a##b
#define FUZZ_CAT(a, b) FUZZ_CAT_(a, b)
#define F(name) FUZZ_CAT(FUZZ_PREFIX, name)       /* F(_assemble): fivebar_elastic_assemble */
#define M(name) FUZZ_CAT(FUZZ_PREFIX_UPPER, name) /* M(_NQ): FIVEBAR_ELASTIC_NQ */

#define NQ ((size_t)M(_NQ))
#define NI ((size_t)M(_NI))
#define NU ((size_t)M(_NU))
#define NF ((size_t)M(_NF))
#define NCUT ((size_t)M(_NCUT))
#define WORK_SIZE ((size_t)M(_WORK_SIZE))

#if defined(FUZZ_TARGET_FORWARD_BATCH) || defined(FUZZ_TARGET_INVERSE_BATCH) || defined(FUZZ_TARGET_ASSEMBLE_BATCH)
#define FUZZ_BATCH_ONLY 1
#else
#define FUZZ_BATCH_ONLY 0
#endif
#if defined(FUZZ_TARGET_FORWARD) || defined(FUZZ_TARGET_FORWARD_BATCH)
#define FUZZ_FAMILY_FORWARD
#elif defined(FUZZ_TARGET_INVERSE) || defined(FUZZ_TARGET_INVERSE_BATCH)
#define FUZZ_FAMILY_INVERSE
#elif defined(FUZZ_TARGET_ASSEMBLE) || defined(FUZZ_TARGET_ASSEMBLE_BATCH)
#define FUZZ_FAMILY_ASSEMBLE
#else
#error "compile with one of -DFUZZ_TARGET_FORWARD, _INVERSE, _ASSEMBLE, _FORWARD_BATCH, _INVERSE_BATCH, _ASSEMBLE_BATCH"
#endif

#ifndef FUZZ_BATCH_RTOL
#define FUZZ_BATCH_RTOL 0.0
#endif

#define MAXSLOT 8
#define MAXBATCH 4
#define SENTINEL_BITS 0x7ff4deadbeef0badULL /* a signalling NaN no function computes */
#define FAILED_SENTINEL ((size_t)0x5a5a5a5aU)
#define WORK_FINITE_PATTERN 12345.678

#define BIT(code) (1u << (code))
#define CODES_FORWARD \
  (BIT(M(_OK)) | BIT(M(_ERR_NULL)) | BIT(M(_ERR_NONFINITE_INPUT)) | BIT(M(_ERR_SINGULAR)) | \
   BIT(M(_ERR_NONFINITE_OUTPUT)))
#define CODES_INVERSE (CODES_FORWARD | BIT(M(_ERR_CLOSURE)))
#define CODES_ASSEMBLE (CODES_FORWARD | BIT(M(_ERR_NO_ASSEMBLY)))

enum { IN, IN_OPT, OUT, OUT_OPT };         /* slot kinds; *_OPT: may be NULL */
enum { R_NONE, R_Q, R_DQ, R_DDQ, R_FEXT }; /* roles, for the chained inputs */

typedef struct {
  const char *name;
  size_t size; /* doubles per state */
  int kind;
  int role;
} slot_def;

typedef int (*single_fn)(double *const *a, double *work);
typedef int (*batch_fn)(size_t n, double *const *a, double *work, size_t *failed);

typedef struct {
  const char *name;
  int nslot;
  slot_def slot[MAXSLOT];
  unsigned codes;
  single_fn single;
  batch_fn batch;
} api_def;

typedef struct {
  int fext_null, optout_null, batch, squash, chain, failed_null, null_required;
  size_t n;
  unsigned null_which;
} ctl_t;

/* ------------------------------------------------------------------------------------------------
 * Thin wrappers: every function as (array of arguments, work). */

#define FWD_SLOTS                                                                              \
  {"q", NQ, IN, R_Q}, {"dq", NQ, IN, R_DQ}, {"tau", NU, IN, R_NONE}, {"f_ext", NF, IN_OPT, R_FEXT}
#define FWD_OUT_SLOTS {"ddq", NQ, OUT, R_NONE}, {"f_cut", NCUT, OUT_OPT, R_NONE}

#ifdef FUZZ_FAMILY_FORWARD
#ifndef FUZZ_NO_LDA
static int s_lda(double *const *a, double *w) { return F(_forward_lda)(a[0], a[1], a[2], a[3], a[4], a[5], w); }
static int b_lda(size_t n, double *const *a, double *w, size_t *failed) {
  return F(_forward_lda_batch)(n, a[0], a[1], a[2], a[3], a[4], a[5], w, failed);
}
#endif
#ifndef FUZZ_NO_SCDD
static int s_scdd(double *const *a, double *w) { return F(_forward_scdd)(a[0], a[1], a[2], a[3], a[4], a[5], w); }
static int b_scdd(size_t n, double *const *a, double *w, size_t *failed) {
  return F(_forward_scdd_batch)(n, a[0], a[1], a[2], a[3], a[4], a[5], w, failed);
}
#endif
#ifndef FUZZ_NO_SCDD_LAGGED
static int s_lagged(double *const *a, double *w) {
  return F(_forward_scdd_lagged)(a[0], a[1], a[2], a[3], a[4], a[5], a[6], w);
}
static int b_lagged(size_t n, double *const *a, double *w, size_t *failed) {
  return F(_forward_scdd_lagged_batch)(n, a[0], a[1], a[2], a[3], a[4], a[5], a[6], w, failed);
}
#endif
#ifndef FUZZ_NO_SCDD_STAB
static int s_stab(double *const *a, double *w) {
  return F(_forward_scdd_stab)(a[0], a[1], a[2], a[3], a[4], a[5], a[6], w);
}
static int b_stab(size_t n, double *const *a, double *w, size_t *failed) {
  return F(_forward_scdd_stab_batch)(n, a[0], a[1], a[2], a[3], a[4], a[5], a[6], w, failed);
}
#endif
#endif /* FUZZ_FAMILY_FORWARD */

#ifdef FUZZ_FAMILY_INVERSE
#if M(_NE) > 0
static int s_inverse(double *const *a, double *w) { return F(_inverse)(a[0], a[1], a[2], a[3], a[4], a[5], w); }
static int b_inverse(size_t n, double *const *a, double *w, size_t *failed) {
  return F(_inverse_batch)(n, a[0], a[1], a[2], a[3], a[4], a[5], w, failed);
}
#else
static int s_inverse(double *const *a, double *w) { return F(_inverse)(a[0], a[1], a[2], a[3], a[4], w); }
static int b_inverse(size_t n, double *const *a, double *w, size_t *failed) {
  return F(_inverse_batch)(n, a[0], a[1], a[2], a[3], a[4], w, failed);
}
#endif
#endif /* FUZZ_FAMILY_INVERSE */

#ifdef FUZZ_FAMILY_ASSEMBLE
static int s_assemble(double *const *a, double *w) { return F(_assemble)(a[0], a[1], a[2], a[3], w); }
static int b_assemble(size_t n, double *const *a, double *w, size_t *failed) {
  return F(_assemble_batch)(n, a[0], a[1], a[2], a[3], w, failed);
}
#endif

static const api_def APIS[] = {
#ifdef FUZZ_FAMILY_FORWARD
#ifndef FUZZ_NO_LDA
    {"forward_lda", 6, {FWD_SLOTS, FWD_OUT_SLOTS}, CODES_FORWARD, s_lda, b_lda},
#endif
#ifndef FUZZ_NO_SCDD
    {"forward_scdd", 6, {FWD_SLOTS, FWD_OUT_SLOTS}, CODES_FORWARD, s_scdd, b_scdd},
#endif
#ifndef FUZZ_NO_SCDD_LAGGED
    {"forward_scdd_lagged", 7, {FWD_SLOTS, {"ddq_lagged", NI, IN, R_NONE}, FWD_OUT_SLOTS}, CODES_FORWARD, s_lagged,
     b_lagged},
#endif
#ifndef FUZZ_NO_SCDD_STAB
    {"forward_scdd_stab", 7, {FWD_SLOTS, {"baumgarte", 2, IN, R_NONE}, FWD_OUT_SLOTS}, CODES_FORWARD, s_stab, b_stab},
#endif
#endif
#ifdef FUZZ_FAMILY_INVERSE
#if M(_NE) > 0
    {"inverse", 6,
     {{"q", NQ, IN, R_Q}, {"dq", NQ, IN, R_DQ}, {"ddq", NQ, IN, R_DDQ}, {"f_ext", NF, IN_OPT, R_FEXT},
      {"tau", NU, OUT, R_NONE}, {"residual", (size_t)M(_NE), OUT_OPT, R_NONE}},
     CODES_INVERSE, s_inverse, b_inverse},
#else
    {"inverse", 5,
     {{"q", NQ, IN, R_Q}, {"dq", NQ, IN, R_DQ}, {"ddq", NQ, IN, R_DDQ}, {"f_ext", NF, IN_OPT, R_FEXT},
      {"tau", NU, OUT, R_NONE}},
     CODES_INVERSE, s_inverse, b_inverse},
#endif
#endif
#ifdef FUZZ_FAMILY_ASSEMBLE
    {"assemble", 4,
     {{"q_ind", NI, IN, R_NONE}, {"dq_ind", NI, IN, R_NONE}, {"q", NQ, OUT, R_NONE}, {"dq", NQ, OUT, R_NONE}},
     CODES_ASSEMBLE, s_assemble, b_assemble},
#endif
};
#define NAPI (sizeof(APIS) / sizeof(APIS[0]))

/* ------------------------------------------------------------------------------------------------
 * Helpers. */

static int is_input(int kind) { return kind == IN || kind == IN_OPT; }

static double *xmalloc(size_t n_doubles) {
  /* Exactly n doubles (at least one, so that a batch of 0 still has a valid pointer). */
  double *p = (double *)malloc((n_doubles ? n_doubles : 1) * sizeof(double));
  if (!p) abort();
  return p;
}

static void fill_bits(double *x, size_t n, uint64_t bits) {
  size_t i;
  for (i = 0; i < n; ++i) memcpy(&x[i], &bits, sizeof bits);
}

static void fill_value(double *x, size_t n, double v) {
  size_t i;
  for (i = 0; i < n; ++i) x[i] = v;
}

static int all_sentinel(const double *x, size_t n) {
  size_t i;
  uint64_t b;
  for (i = 0; i < n; ++i) {
    memcpy(&b, &x[i], sizeof b);
    if (b != SENTINEL_BITS) return 0;
  }
  return 1;
}

static int all_finite(const double *x, size_t n) {
  size_t i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(x[i])) return 0;
  }
  return 1;
}

static uint64_t bits_of(double x) {
  uint64_t b;
  memcpy(&b, &x, sizeof b);
  return b;
}

/* One call's arguments, as passed. */
typedef struct {
  const api_def *api;
  const ctl_t *ctl;
  int batch;
  size_t n;       /* states (1 for a single call) */
  size_t cnt;     /* states allocated: max(n, 1) */
  double *buf[MAXSLOT]; /* allocations */
  double *arg[MAXSLOT]; /* what is passed: buf[s] or NULL */
  double *work;
  int null_slot; /* slot passed as NULL although required, MAXSLOT: work, -1: none */
} call_t;

static void dump_array(const char *name, const double *x, size_t n) {
  size_t i;
  if (!x) {
    fprintf(stderr, "  %-10s NULL\n", name);
    return;
  }
  fprintf(stderr, "  %-10s", name);
  for (i = 0; i < n; ++i) fprintf(stderr, " %a (0x%016llx)", x[i], (unsigned long long)bits_of(x[i]));
  fprintf(stderr, "\n");
}

static void fail(const call_t *c, const char *what, int status, size_t index) {
  int s;
  fprintf(stderr, "\n==== fuzz.c: CHECK FAILED: " FUZZ_STR(FUZZ_PREFIX) "_%s%s: %s\n", c->api->name,
          c->batch ? "_batch" : "", what);
  fprintf(stderr, "  status %d (%s), n %zu, state/index %zu, flags: f_ext %s, optional output %s, failed %s,"
                  " squash %d, chain %d, NULL slot %d\n",
          status, F(_status_string)(status), c->n, index, c->ctl->fext_null ? "NULL" : "set",
          c->ctl->optout_null ? "NULL" : "set", c->ctl->failed_null ? "NULL" : "set", c->ctl->squash, c->ctl->chain,
          c->null_slot);
  for (s = 0; s < c->api->nslot; ++s) {
    if (is_input(c->api->slot[s].kind)) dump_array(c->api->slot[s].name, c->arg[s], c->api->slot[s].size * c->n);
  }
  abort();
}

/* ------------------------------------------------------------------------------------------------
 * Inputs. */

typedef struct {
  const uint8_t *data;
  size_t ndoubles, pos;
} stream_t;

static double next_double(stream_t *st) {
  double x = 0.0;
  if (st->pos < st->ndoubles) memcpy(&x, st->data + 8 * st->pos, sizeof x);
  st->pos++;
  return x;
}

/* q, dq from assemble (first NI values of q and dq as independent state); for inverse also
 * ddq from a forward method (tau = the first NU values of ddq). Leaves the raw values when a step fails. */
static void chain_state(const call_t *c, size_t k) {
  double qi[M(_NQ)], dqi[M(_NQ)], q[M(_NQ)], dq[M(_NQ)], tau[M(_NQ) > M(_NU) ? M(_NQ) : M(_NU)], ddq[M(_NQ)];
  double *pq = NULL, *pdq = NULL, *pddq = NULL;
  const double *pfext = NULL;
  double *work = xmalloc(WORK_SIZE);
  int s, status;
  for (s = 0; s < c->api->nslot; ++s) {
    double *x = c->buf[s] + k * c->api->slot[s].size;
    switch (c->api->slot[s].role) {
      case R_Q: pq = x; break;
      case R_DQ: pdq = x; break;
      case R_DDQ: pddq = x; break;
      case R_FEXT: pfext = c->arg[s] ? x : NULL; break;
      default: break;
    }
  }
  if (pq && pdq) {
    memcpy(qi, pq, NI * sizeof(double));
    memcpy(dqi, pdq, NI * sizeof(double));
    status = F(_assemble)(qi, dqi, q, dq, work);
    if (status == M(_OK)) {
      memcpy(pq, q, NQ * sizeof(double));
      memcpy(pdq, dq, NQ * sizeof(double));
    }
  }
  if (pq && pdq && pddq) {
    memcpy(tau, pddq, NU * sizeof(double));
#ifndef FUZZ_NO_LDA
    status = F(_forward_lda)(pq, pdq, tau, pfext, ddq, NULL, work);
#else
    status = F(_forward_scdd)(pq, pdq, tau, pfext, ddq, NULL, work);
#endif
    if (status == M(_OK)) memcpy(pddq, ddq, NQ * sizeof(double));
  }
  free(work);
}

/* 1 when state k has a non-finite value in an input that is passed. */
static int state_nonfinite(const call_t *c, size_t k) {
  int s;
  for (s = 0; s < c->api->nslot; ++s) {
    size_t m = c->api->slot[s].size;
    if (is_input(c->api->slot[s].kind) && c->arg[s] && !all_finite(c->arg[s] + k * m, m)) return 1;
  }
  return 0;
}

/* ------------------------------------------------------------------------------------------------
 * One call, made twice with different work contents; returns the status, outputs left in buf. */

static int invoke(const call_t *c, uint64_t work_bits, double work_value, size_t *failed) {
  int s;
  for (s = 0; s < c->api->nslot; ++s) {
    if (!is_input(c->api->slot[s].kind)) fill_bits(c->buf[s], c->api->slot[s].size * c->cnt, SENTINEL_BITS);
  }
  if (work_bits)
    fill_bits(c->work, WORK_SIZE, work_bits);
  else
    fill_value(c->work, WORK_SIZE, work_value);
  if (failed) *failed = FAILED_SENTINEL;
  {
    double *w = c->null_slot == MAXSLOT ? NULL : c->work;
    return c->batch ? c->api->batch(c->n, c->arg, w, failed) : c->api->single(c->arg, w);
  }
}

static int output_state_sentinel(const call_t *c, size_t k) {
  int s;
  for (s = 0; s < c->api->nslot; ++s) {
    size_t m = c->api->slot[s].size;
    if (!is_input(c->api->slot[s].kind) && !all_sentinel(c->buf[s] + k * m, m)) return 0;
  }
  return 1;
}

/* Every passed output of state k finite (the sentinel is a NaN, so this also means written). */
static int output_state_finite(const call_t *c, size_t k) {
  int s;
  for (s = 0; s < c->api->nslot; ++s) {
    size_t m = c->api->slot[s].size;
    if (!is_input(c->api->slot[s].kind) && c->arg[s] && !all_finite(c->buf[s] + k * m, m)) return 0;
  }
  return 1;
}

static void check_contract(const call_t *c, int status, const size_t *failed) {
  size_t k, first_bad;
  if (status < 0 || status > 31 || !(c->api->codes & BIT(status)))
    fail(c, "status not documented for this function", status, 0);
  if (c->null_slot >= 0) {
    if (status != M(_ERR_NULL)) fail(c, "a required pointer is NULL but the status is not ERR_NULL", status, 0);
    if (c->batch && failed && *failed != 0) fail(c, "ERR_NULL from a batch but *failed != 0", status, *failed);
    for (k = 0; k < c->cnt; ++k) {
      if (!output_state_sentinel(c, k)) fail(c, "ERR_NULL but an output was written", status, k);
    }
    return;
  }
  if (status == M(_ERR_NULL)) fail(c, "ERR_NULL although every required pointer is set", status, 0);
  if (status == M(_OK)) {
    for (k = 0; k < c->n; ++k) {
      if (!output_state_finite(c, k)) fail(c, "OK but an output is not finite (or not written)", status, k);
      if (state_nonfinite(c, k)) fail(c, "OK although an input is not finite", status, k);
    }
    /* outputs passed as NULL were never written, and a batch of 0 writes nothing */
    for (k = 0; k < c->cnt; ++k) {
      int s;
      for (s = 0; s < c->api->nslot; ++s) {
        size_t m = c->api->slot[s].size;
        if (!is_input(c->api->slot[s].kind) && (!c->arg[s] || c->n == 0) && !all_sentinel(c->buf[s] + k * m, m))
          fail(c, "a buffer not passed (NULL / n = 0) was written", status, k);
      }
    }
    return;
  }
  /* error: find the failing state */
  if (c->batch && failed) {
    if (*failed >= c->n) fail(c, "batch error but *failed is not a state index", status, *failed);
    first_bad = *failed;
  } else if (c->batch) {
    for (first_bad = 0; first_bad < c->n && !output_state_sentinel(c, first_bad); ++first_bad) {
    }
    if (first_bad == c->n) fail(c, "batch error (failed = NULL) but every state was written", status, first_bad);
  } else {
    first_bad = 0;
  }
  for (k = 0; k < first_bad; ++k) {
    if (!output_state_finite(c, k)) fail(c, "batch: a state before *failed is not written or not finite", status, k);
    if (state_nonfinite(c, k)) fail(c, "batch: a state before *failed has a non-finite input", status, k);
  }
  for (k = first_bad; k < c->cnt; ++k) {
    if (!output_state_sentinel(c, k)) fail(c, "error status but the output of this state was written", status, k);
  }
  if ((status == M(_ERR_NONFINITE_INPUT)) != state_nonfinite(c, first_bad))
    fail(c, "ERR_NONFINITE_INPUT does not match the failing state's inputs", status, first_bad);
}

static int close_enough(double a, double b) {
  if (bits_of(a) == bits_of(b)) return 1;
  return FUZZ_BATCH_RTOL > 0.0 && fabs(a - b) <= FUZZ_BATCH_RTOL * (fabs(a) > fabs(b) ? fabs(a) : fabs(b));
}

/* The batch against the single function called state by state. */
static void cross_check_batch(const call_t *c, int status, const size_t *failed) {
  const api_def *api = c->api;
  double *arg[MAXSLOT], *own[MAXSLOT];
  double *work = xmalloc(WORK_SIZE);
  size_t k, i;
  int s, st = M(_OK);
  for (s = 0; s < api->nslot; ++s) own[s] = is_input(api->slot[s].kind) ? NULL : xmalloc(api->slot[s].size);
  for (k = 0; k < c->n; ++k) {
    for (s = 0; s < api->nslot; ++s) {
      size_t m = api->slot[s].size;
      if (is_input(api->slot[s].kind)) {
        arg[s] = c->arg[s] ? c->arg[s] + k * m : NULL;
      } else {
        fill_bits(own[s], m, SENTINEL_BITS);
        arg[s] = c->arg[s] ? own[s] : NULL;
      }
    }
    fill_bits(work, WORK_SIZE, SENTINEL_BITS);
    st = api->single(arg, work);
    if (st != M(_OK)) break;
    for (s = 0; s < api->nslot; ++s) {
      size_t m = api->slot[s].size;
      if (is_input(api->slot[s].kind) || !c->arg[s]) continue;
      for (i = 0; i < m; ++i) {
        if (!close_enough(c->buf[s][k * m + i], own[s][i]))
          fail(c, "batch output differs from the single function's for this state", status, k);
      }
    }
  }
  if (st != status) fail(c, "batch status differs from the single function's at the first failing state", st, k);
  if (status != M(_OK) && failed && *failed != k)
    fail(c, "batch *failed differs from the first failing state", status, k);
  for (s = 0; s < api->nslot; ++s) free(own[s]);
  free(work);
}

#ifdef FUZZ_STATS
/* -DFUZZ_STATS: how often each function returned each status, printed at exit (to see which paths a run reached). */
static unsigned long stats[sizeof(APIS) / sizeof(APIS[0])][2][32];
static void print_stats(void) {
  size_t a;
  int b, st;
  for (a = 0; a < sizeof(APIS) / sizeof(APIS[0]); ++a) {
    for (b = 0; b < 2; ++b) {
      fprintf(stderr, "FUZZ_STATS %s%s:", APIS[a].name, b ? "_batch" : "");
      for (st = 0; st < 32; ++st) {
        if (stats[a][b][st]) fprintf(stderr, " %d:%lu", st, stats[a][b][st]);
      }
      fprintf(stderr, "\n");
    }
  }
}
#endif

/* The optional output (f_cut, residual) is only extra: called again without it, the status is the same
 * (save that ERR_NONFINITE_OUTPUT may come from the optional output alone) and so are the required
 * outputs, bit for bit. out1: the outputs of the call with it. The lean kernels take this path. */
static void check_without_optional_output(call_t *c, int status, double *const *out1) {
  int s, opt = -1, status2;
  for (s = 0; s < c->api->nslot; ++s) {
    if (c->api->slot[s].kind == OUT_OPT && c->arg[s]) opt = s;
  }
  if (opt < 0) return;
  c->arg[opt] = NULL;
  status2 = invoke(c, SENTINEL_BITS, 0.0, NULL);
  c->arg[opt] = c->buf[opt];
  if (status == M(_ERR_NONFINITE_OUTPUT) ? !(status2 == M(_OK) || status2 == status) : status2 != status)
    fail(c, "the status changes when the optional output is NULL", status2, (size_t)status);
  if (status2 != M(_OK) || status != M(_OK)) return;
  for (s = 0; s < c->api->nslot; ++s) {
    if (c->api->slot[s].kind == OUT && memcmp(out1[s], c->buf[s], c->api->slot[s].size * sizeof(double)) != 0)
      fail(c, "a required output changes when the optional output is NULL", status2, 0);
  }
}

static void run_api(const api_def *api, const uint8_t *data, size_t ndoubles, const ctl_t *ctl, int batch) {
  call_t c;
  stream_t st;
  double *copy_in[MAXSLOT], *out1[MAXSLOT];
  size_t k, i, failed1 = 0, failed2 = 0, *failed_ptr1, *failed_ptr2;
  int s, status1, status2;

  memset(&c, 0, sizeof c);
  c.api = api;
  c.ctl = ctl;
  c.batch = batch;
  c.n = batch ? ctl->n : 1;
  c.cnt = c.n ? c.n : 1;
  c.null_slot = -1;
  for (s = 0; s < api->nslot; ++s) {
    size_t len = api->slot[s].size * c.cnt;
    c.buf[s] = xmalloc(len);
    fill_value(c.buf[s], len, 0.0);
    c.arg[s] = c.buf[s];
    if (api->slot[s].kind == IN_OPT && ctl->fext_null) c.arg[s] = NULL;
    if (api->slot[s].kind == OUT_OPT && ctl->optout_null) c.arg[s] = NULL;
  }
  c.work = xmalloc(WORK_SIZE);

  /* inputs, state by state, from the stream (also for arguments passed as NULL: a stable layout) */
  st.data = data;
  st.ndoubles = ndoubles;
  st.pos = 0;
  for (k = 0; k < c.n; ++k) {
    for (s = 0; s < api->nslot; ++s) {
      if (!is_input(api->slot[s].kind)) continue;
      for (i = 0; i < api->slot[s].size; ++i) {
        double x = next_double(&st);
        c.buf[s][k * api->slot[s].size + i] = ctl->squash ? fmod(x, 8.0) : x;
      }
    }
  }
  if (ctl->chain) {
    for (k = 0; k < c.n; ++k) chain_state(&c, k);
  }
  if (ctl->null_required) {
    int cand[MAXSLOT + 1], ncand = 0;
    for (s = 0; s < api->nslot; ++s) {
      if (api->slot[s].kind == IN || api->slot[s].kind == OUT) cand[ncand++] = s;
    }
    cand[ncand++] = MAXSLOT; /* work */
    c.null_slot = cand[ctl->null_which % (unsigned)ncand];
    if (c.null_slot < MAXSLOT) c.arg[c.null_slot] = NULL;
  }
  for (s = 0; s < api->nslot; ++s) {
    size_t len = api->slot[s].size * c.cnt;
    copy_in[s] = NULL;
    out1[s] = NULL;
    if (is_input(api->slot[s].kind)) {
      copy_in[s] = xmalloc(len);
      memcpy(copy_in[s], c.buf[s], len * sizeof(double));
    } else {
      out1[s] = xmalloc(len);
    }
  }

  failed_ptr1 = ctl->failed_null ? NULL : &failed1;
  failed_ptr2 = ctl->failed_null ? NULL : &failed2;
  status1 = invoke(&c, SENTINEL_BITS, 0.0, failed_ptr1);
  for (s = 0; s < api->nslot; ++s) {
    if (out1[s]) memcpy(out1[s], c.buf[s], api->slot[s].size * c.cnt * sizeof(double));
  }
  status2 = invoke(&c, 0, WORK_FINITE_PATTERN, failed_ptr2);
  if (status1 != status2) fail(&c, "the status depends on the previous contents of work", status1, (size_t)status2);
  if (batch && failed_ptr1 && failed1 != failed2)
    fail(&c, "*failed depends on the previous contents of work", status1, failed2);
  for (s = 0; s < api->nslot; ++s) {
    size_t len = api->slot[s].size * c.cnt;
    if (out1[s] && memcmp(out1[s], c.buf[s], len * sizeof(double)) != 0)
      fail(&c, "an output depends on the previous contents of work (reads work it did not write)", status1, 0);
    if (copy_in[s] && memcmp(copy_in[s], c.buf[s], len * sizeof(double)) != 0)
      fail(&c, "an input array was modified", status1, 0);
  }
  check_contract(&c, status1, failed_ptr1);
#ifdef FUZZ_STATS
  if (status1 >= 0 && status1 < 32) ++stats[api - APIS][batch][status1];
#endif
  if (batch && c.null_slot < 0) cross_check_batch(&c, status1, failed_ptr1);
  if (!batch && c.null_slot < 0) check_without_optional_output(&c, status1, out1);

  for (s = 0; s < api->nslot; ++s) {
    free(c.buf[s]);
    free(copy_in[s]);
    free(out1[s]);
  }
  free(c.work);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  size_t ndoubles = size / 8, nctl = size % 8, a;
  uint8_t cb[8] = {0};
  ctl_t ctl;
#ifdef FUZZ_STATS
  static int registered = 0;
  if (!registered) registered = !atexit(print_stats);
#endif
  if (F(_work_size)() != WORK_SIZE) {
    fprintf(stderr, "fuzz.c: " FUZZ_STR(FUZZ_PREFIX) "_work_size() = %zu, the header says %zu\n", F(_work_size)(),
            WORK_SIZE);
    abort();
  }
  if (nctl) memcpy(cb, data + 8 * ndoubles, nctl);
  ctl.fext_null = (cb[0] >> 0) & 1;
  ctl.optout_null = (cb[0] >> 1) & 1;
  ctl.batch = FUZZ_BATCH_ONLY || ((cb[0] >> 2) & 1);
  ctl.squash = (cb[0] >> 3) & 1;
  ctl.chain = (cb[0] >> 4) & 1;
  ctl.failed_null = (cb[0] >> 5) & 1;
  ctl.null_required = ((cb[0] >> 6) & 3) == 3 && (cb[2] & 0x80);
  ctl.n = (size_t)((cb[1] + 2) % (MAXBATCH + 1));
  ctl.null_which = cb[2] & 0x7fu;
  for (a = 0; a < NAPI; ++a) {
    if (!FUZZ_BATCH_ONLY) run_api(&APIS[a], data, ndoubles, &ctl, 0);
    if (ctl.batch) run_api(&APIS[a], data, ndoubles, &ctl, 1);
  }
  return 0;
}
