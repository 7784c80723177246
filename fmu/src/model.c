/*
 * Dynamics of the planar two-link arm (NOTES section 1), in the arithmetic
 * order of plant/dynamics.py and plant/stepper.py so that the FMU's
 * Co-Simulation matches the native stepper to rounding:
 *
 *   m11 = a + 2 b cos q2,  m12 = d + b cos q2,  m22 = d
 *   a = J1 + J2 + m1 l1^2 + m2 (L1^2 + l2^2),  b = m2 L1 l2,  d = J2 + m2 l2^2
 *   h1 = -b sin q2 (dq2^2 + 2 dq1 dq2),  h2 = b sin q2 dq1^2
 *   ddq = M^-1 ((tau + tau_f) - h)
 *
 * with the joint friction of plant/friction.py (the one law ptlum uses),
 *
 *   tau_f,i = -b_i dq_i - cf_i tanh(dq_i / COULOMB_VELOCITY),  COULOMB_VELOCITY = 0.01 rad/s,
 *
 * added only when some coefficient is nonzero, so that an arm without friction
 * computes exactly what it did before friction existed.
 */
#include <math.h>

#include "model.h"

/* The velocity scale of the smooth Coulomb law, 0.01 rad/s: equal to
 * plant/friction.COULOMB_VELOCITY (a test reads both). The tanh is math.h's, the
 * function Python's math.tanh calls, so the native stepper computes the same bits. */
#define COULOMB_VELOCITY 1e-2

void model_set_defaults(ModelData *m) {
    m->m1 = DEFAULT_M1;
    m->m2 = DEFAULT_M2;
    m->L1 = DEFAULT_L1;
    m->L2 = DEFAULT_L2;
    m->J1 = DEFAULT_J1;
    m->J2 = DEFAULT_J2;
    m->max_step = DEFAULT_MAX_STEP;
    m->passive_joint = DEFAULT_PASSIVE_JOINT;
    m->b[0] = m->b[1] = DEFAULT_B;
    m->cf[0] = m->cf[1] = DEFAULT_CF;
    m->tau[0] = m->tau[1] = 0.0;
    m->tau_dist[0] = m->tau_dist[1] = 0.0;
    m->x[0] = DEFAULT_Q1;
    m->x[1] = DEFAULT_Q2;
    m->x[2] = m->x[3] = 0.0;
    m->time = 0.0;
}

static int positive_finite(double v) { return isfinite(v) && v > 0.0; }
static int nonnegative_finite(double v) { return isfinite(v) && v >= 0.0; }

const char *model_check_parameters(const ModelData *m) {
    if (!positive_finite(m->m1)) return "m1";
    if (!positive_finite(m->m2)) return "m2";
    if (!positive_finite(m->L1)) return "L1";
    if (!positive_finite(m->L2)) return "L2";
    if (!positive_finite(m->J1)) return "J1";
    if (!positive_finite(m->J2)) return "J2";
    if (!positive_finite(m->max_step)) return "max_step";
    if (m->passive_joint < 0 || m->passive_joint > 2) return "passive_joint";
    if (!nonnegative_finite(m->b[0])) return "b1";
    if (!nonnegative_finite(m->b[1])) return "b2";
    if (!nonnegative_finite(m->cf[0])) return "cf1";
    if (!nonnegative_finite(m->cf[1])) return "cf2";
    return 0;
}

void model_applied_torque(const ModelData *m, double applied[2]) {
    applied[0] = m->tau[0];
    applied[1] = m->tau[1];
    if (m->passive_joint == 1 || m->passive_joint == 2) applied[m->passive_joint - 1] = 0.0;
    applied[0] = applied[0] + m->tau_dist[0];
    applied[1] = applied[1] + m->tau_dist[1];
}

static int has_friction(const ModelData *m) {
    return m->b[0] != 0.0 || m->b[1] != 0.0 || m->cf[0] != 0.0 || m->cf[1] != 0.0;
}

/* plant.friction.joint_friction, in its order. */
static double joint_friction(double dq, double b, double cf) {
    return -b * dq - cf * tanh(dq / COULOMB_VELOCITY);
}

void model_derivatives(const ModelData *m, const double x[N_STATES],
                       const double applied[2], double dx[N_STATES]) {
    const double l1 = 0.5 * m->L1, l2 = 0.5 * m->L2;
    const double a = m->J1 + m->J2 + m->m1 * (l1 * l1) + m->m2 * (m->L1 * m->L1 + l2 * l2);
    const double b = m->m2 * m->L1 * l2;
    const double d = m->J2 + m->m2 * (l2 * l2);
    const double c2 = cos(x[1]);
    const double m11 = a + 2.0 * b * c2, m12 = d + b * c2, m22 = d;
    const double bs = b * sin(x[1]);
    const double dq1 = x[2], dq2 = x[3];
    const double h1 = -bs * (dq2 * dq2 + 2.0 * dq1 * dq2);
    const double h2 = bs * dq1 * dq1;
    const double det = m11 * m22 - m12 * m12;
    double tau1 = applied[0], tau2 = applied[1];
    double r1, r2;
    if (has_friction(m)) {
        tau1 = tau1 + joint_friction(dq1, m->b[0], m->cf[0]);
        tau2 = tau2 + joint_friction(dq2, m->b[1], m->cf[1]);
    }
    r1 = tau1 - h1;
    r2 = tau2 - h2;
    dx[0] = dq1;
    dx[1] = dq2;
    dx[2] = (m22 * r1 - m12 * r2) / det;
    dx[3] = (m11 * r2 - m12 * r1) / det;
}

long model_substeps(double h, double max_step) {
    const double ratio = h / max_step;
    double nearest;
    if (!(ratio <= SUBSTEP_LIMIT)) return 0;
    /* Python's round() breaks ties to even, floor(r + 0.5) up: the two differ
     * only at a tie, which is 0.5 away from a whole number and so takes ceil. */
    nearest = floor(ratio + 0.5);
    if (fabs(ratio - nearest) <= SUBSTEP_WHOLE_TOLERANCE * (nearest > 1.0 ? nearest : 1.0))
        return nearest > 1.0 ? (long)nearest : 1;
    return ceil(ratio) > 1.0 ? (long)ceil(ratio) : 1;
}

void model_rk4(const ModelData *m, double h, long n, double x_end[N_STATES]) {
    const double dt = h / (double)n;
    const double half = 0.5 * dt, sixth = dt / 6.0;
    double applied[2], x[N_STATES], k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES],
        y[N_STATES];
    long step;
    int i;
    model_applied_torque(m, applied);
    for (i = 0; i < N_STATES; i++) x[i] = m->x[i];
    for (step = 0; step < n; step++) {
        model_derivatives(m, x, applied, k1);
        for (i = 0; i < N_STATES; i++) y[i] = x[i] + half * k1[i];
        model_derivatives(m, y, applied, k2);
        for (i = 0; i < N_STATES; i++) y[i] = x[i] + half * k2[i];
        model_derivatives(m, y, applied, k3);
        for (i = 0; i < N_STATES; i++) y[i] = x[i] + dt * k3[i];
        model_derivatives(m, y, applied, k4);
        for (i = 0; i < N_STATES; i++)
            x[i] = x[i] + sixth * (((k1[i] + 2.0 * k2[i]) + 2.0 * k3[i]) + k4[i]);
    }
    for (i = 0; i < N_STATES; i++) x_end[i] = x[i];
}
