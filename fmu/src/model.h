/*
 * The planar two-link arm: model data and dynamics (NOTES section 1), kept
 * apart from the FMI layer (fmi2.c) so that the physics reads on one page.
 */
#ifndef PTLUM_MODEL_H
#define PTLUM_MODEL_H

#include "config.h"

typedef struct {
    /* parameters */
    double m1, m2, L1, L2, J1, J2;
    double max_step;
    int passive_joint;              /* 0 fully actuated, 1 Acrobot, 2 Pendubot */
    double b[2];                    /* viscous friction of joints 1, 2 (N.m.s/rad) */
    double cf[2];                   /* Coulomb friction of joints 1, 2 (N.m) */
    /* inputs, held over a communication step */
    double tau[2];                  /* commanded torque */
    double tau_dist[2];             /* external disturbance, acts on any joint */
    /* continuous state [q1, q2, dq1, dq2] and time */
    double x[N_STATES];
    double time;
} ModelData;

/* Reset every variable to its start value. */
void model_set_defaults(ModelData *m);

/* NULL when the parameters are usable, else a static text naming the first bad one. */
const char *model_check_parameters(const ModelData *m);

/* The torque the joints feel: the command with the passive entry zeroed,
 * plus the disturbance (plant.stepper.actuated_torque). */
void model_applied_torque(const ModelData *m, double applied[2]);

/* dx = f(x) for the applied torque; the joints' friction at x is added to it. */
void model_derivatives(const ModelData *m, const double x[N_STATES],
                       const double applied[2], double dx[N_STATES]);

/* Number of equal RK4 substeps for an interval h (plant.stepper.substeps);
 * 0 when h / max_step exceeds SUBSTEP_LIMIT. */
long model_substeps(double h, double max_step);

/* Advance x over h with the inputs held, by n equal RK4 substeps
 * (plant.stepper.rk4_step); writes the result to x_end. */
void model_rk4(const ModelData *m, double h, long n, double x_end[N_STATES]);

#endif
