/* controller.c -- computed-torque control of the rigid five-bar with the generated C, the way a
 * controller embeds it (docs/embedding.md walks through this file; `make run` builds and runs it).
 *
 * Every cycle (1 kHz, 0.5 s) the controller reads the measured drive angles and rates (the
 * independent coordinates qa_1, qa_2), assembles the tree state from them, asks for the reference's
 * acceleration plus PD on the tracking error, and gets the drive torques from the inverse dynamics.
 * A simulated robot (fivebar_simulate, one RK4 step per cycle, torques held) stands in for the
 * hardware. Only fivebar.h is needed; every status is checked.
 */
#include <math.h>
#include <stdio.h>

#include "fivebar.h"

#define PI 3.14159265358979323846
#define RATE 1000.0 /* control rate, Hz */
#define CYCLES 500  /* 0.5 s */
#define OMEGA 40.0  /* PD: e'' + 2 OMEGA e' + OMEGA^2 e = 0, critically damped, rad/s */

/* Reference per drive: q_ref(t) = C + A (1 - cos(W t)), starting at rest at C. */
static const double REF_C[FIVEBAR_NI] = {2.0, 1.1};       /* rad */
static const double REF_A[FIVEBAR_NI] = {0.2, -0.15};     /* rad */
static const double REF_W[FIVEBAR_NI] = {2 * PI, 4 * PI}; /* rad/s */

/* Where qa_1, qa_2 sit in the tree order qa_1, qp_1, qa_2, qp_2 (fivebar.h). */
static const int IND[FIVEBAR_NI] = {0, 2};

/* Work memory, owned here: no allocation anywhere. One array per thread that calls the model. */
static double work[FIVEBAR_WORK_SIZE];
static double sim_work[FIVEBAR_SIMULATE_WORK_SIZE]; /* the simulated robot's own */

/* Print a failed call's status and say so (0); 1 when it succeeded. */
static int ok(int status, const char *what) {
  if (status == FIVEBAR_OK) return 1;
  fprintf(stderr, "controller: %s: %s (status %d)\n", what, fivebar_status_string(status), status);
  return 0;
}

/* The reference and its rate and acceleration at time t. */
static void reference(double t, double r[], double dr[], double ddr[]) {
  int i;
  for (i = 0; i < FIVEBAR_NI; ++i) {
    double w = REF_W[i];
    r[i] = REF_C[i] + REF_A[i] * (1.0 - cos(w * t));
    dr[i] = REF_A[i] * w * sin(w * t);
    ddr[i] = REF_A[i] * w * w * cos(w * t);
  }
}

/* One control cycle: torques tau from the measured state (q_ind, dq_ind) at time t; *err gets the
 * largest tracking error. Returns 0 when a call failed (already printed). */
static int control(double t, const double q_ind[], const double dq_ind[], double tau[], double *err) {
  static const double no_tau[FIVEBAR_NU] = {0.0, 0.0};
  double r[FIVEBAR_NI], dr[FIVEBAR_NI], ddr[FIVEBAR_NI], a[FIVEBAR_NI];
  double q[FIVEBAR_NQ], dq[FIVEBAR_NQ], ddq[FIVEBAR_NQ], w[FIVEBAR_NQ], unused[FIVEBAR_NQ];
  int i;

  /* 1. Desired drive accelerations: the reference's plus PD on the error. */
  reference(t, r, dr, ddr);
  *err = 0.0;
  for (i = 0; i < FIVEBAR_NI; ++i) {
    double e = r[i] - q_ind[i], de = dr[i] - dq_ind[i];
    a[i] = ddr[i] + 2.0 * OMEGA * de + OMEGA * OMEGA * e;
    if (fabs(e) > *err) *err = fabs(e);
  }

  /* 2. The tree state (passive joints too) from the measured drives. */
  if (!ok(fivebar_assemble(q_ind, dq_ind, q, dq, work), "fivebar_assemble")) return 0;

  /* 3. Tree accelerations with drive part a. The closure makes them ddq = W a + w0, where dq = W dq_ind
   * is what assemble computes for rates. With the drives off they are ddq0 = W a0 + w0 (forward
   * dynamics at tau = 0), so ddq = ddq0 + W (a - a0): assemble applies W to a - a0. */
  if (!ok(fivebar_forward_lda(q, dq, no_tau, NULL, ddq, NULL, work), "fivebar_forward_lda")) return 0;
  for (i = 0; i < FIVEBAR_NI; ++i) a[i] -= ddq[IND[i]];
  if (!ok(fivebar_assemble(q_ind, a, unused, w, work), "fivebar_assemble")) return 0;
  for (i = 0; i < FIVEBAR_NQ; ++i) ddq[i] += w[i];

  /* 4. The torques that produce them (no external force: NULL). */
  return ok(fivebar_inverse(q, dq, ddq, NULL, tau, work), "fivebar_inverse");
}

/* The robot, simulated: one RK4 step of a cycle from (q_ind, dq_ind) with tau held; writes the new
 * state back. Rows 0 and 1 of the output are the tree state at the step's start and end. */
static int robot(double q_ind[], double dq_ind[], const double tau[]) {
  fivebar_sim_options opt;
  double q[2 * FIVEBAR_NQ], dq[2 * FIVEBAR_NQ];
  size_t failed;
  int i;
  fivebar_sim_options_default(&opt);
  opt.method = FIVEBAR_METHOD_LDA;
  if (!ok(fivebar_simulate(&opt, 1, 1.0 / RATE, q_ind, dq_ind, tau, 1, NULL, 1, q, dq, NULL, NULL, sim_work,
                           &failed), "fivebar_simulate")) return 0;
  for (i = 0; i < FIVEBAR_NI; ++i) {
    q_ind[i] = q[FIVEBAR_NQ + IND[i]];
    dq_ind[i] = dq[FIVEBAR_NQ + IND[i]];
  }
  return 1;
}

int main(void) {
  double q_ind[FIVEBAR_NI], dq_ind[FIVEBAR_NI], tau[FIVEBAR_NU];
  double meas_q[FIVEBAR_NI], meas_dq[FIVEBAR_NI]; /* the last cycle's measurement */
  double t = 0.0, err, max_err = 0.0;
  int k, i, k_max = 0;

  for (i = 0; i < FIVEBAR_NI; ++i) { /* the robot starts at rest where the reference starts */
    q_ind[i] = REF_C[i];
    dq_ind[i] = 0.0;
  }
  for (k = 0; k < CYCLES; ++k) {
    t = k / RATE;
    for (i = 0; i < FIVEBAR_NI; ++i) { /* read the sensors */
      meas_q[i] = q_ind[i];
      meas_dq[i] = dq_ind[i];
    }
    if (!control(t, meas_q, meas_dq, tau, &err)) return 1;
    if (err > max_err) {
      max_err = err;
      k_max = k;
    }
    if (!robot(q_ind, dq_ind, tau)) return 1; /* the torques act until the next cycle */
  }

  printf("cycles: %d at %g Hz (%g s)\n", CYCLES, RATE, CYCLES / RATE);
  printf("largest tracking error: %.17g rad (cycle %d)\n", max_err, k_max);
  printf("last cycle: t = %.17g s\n", t);
  printf("  q_ind  = %.17g %.17g rad\n", meas_q[0], meas_q[1]);
  printf("  dq_ind = %.17g %.17g rad/s\n", meas_dq[0], meas_dq[1]);
  printf("  tau    = %.17g %.17g N m\n", tau[0], tau[1]);
  return 0;
}
