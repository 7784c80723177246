/*
 * Configuration of the PlanarTwoLink FMU: identity, value references and
 * default values. modelDescription.xml (FMI 2.0) and modelDescription3.xml
 * (FMI 3.0) state the same numbers; tests hold them equal (fmu/build.py also
 * refuses to build when the GUID or the instantiation token differs).
 */
#ifndef PTLUM_CONFIG_H
#define PTLUM_CONFIG_H

#define MODEL_IDENTIFIER "PlanarTwoLink"
/* Change whenever the variables of modelDescription.xml change. */
#define MODEL_GUID "{6d1c96be-5df8-42be-a422-8aa508710ce4}"
/* FMI 3.0's instantiationToken: its own, as its variables differ (time, VR 0).
 * Change whenever the variables of modelDescription3.xml change. */
#define MODEL_INSTANTIATION_TOKEN "{2fab323d-ce7d-4c61-9596-a196dad38778}"

#define N_STATES 4
#define N_EVENT_INDICATORS 0

/* Value references (one namespace for all types, none reused). They start at 1:
 * FMI 3.0 gives 0 to the independent variable time. New variables are appended;
 * none is ever renumbered. */
typedef enum {
    VR_Q1 = 1, VR_Q2, VR_DQ1, VR_DQ2,                 /* outputs and states */
    VR_DER_Q1, VR_DER_Q2, VR_DER_DQ1, VR_DER_DQ2,     /* state derivatives  */
    VR_TAU1, VR_TAU2, VR_TAU1_DIST, VR_TAU2_DIST,     /* inputs             */
    VR_M1, VR_M2, VR_L1, VR_L2, VR_J1, VR_J2,         /* parameters         */
    VR_MAX_STEP,
    VR_PASSIVE_JOINT,                                  /* Integer parameter  */
    VR_B1, VR_B2, VR_CF1, VR_CF2                       /* friction parameters */
} ValueReference;

#define VR_LAST VR_CF2

/* Defaults: Simulation I, Pendubot (paper Table 1-2, NOTES section 6). */
#define DEFAULT_M1 0.2
#define DEFAULT_M2 0.5
#define DEFAULT_L1 0.5
#define DEFAULT_L2 0.8
#define DEFAULT_J1 0.0042
#define DEFAULT_J2 0.0267
#define DEFAULT_MAX_STEP 1e-3
#define DEFAULT_PASSIVE_JOINT 2
#define DEFAULT_Q1 2.8
#define DEFAULT_Q2 1.9
/* No joint friction (b1, b2 in N.m.s/rad; cf1, cf2 in N.m). */
#define DEFAULT_B 0.0
#define DEFAULT_CF 0.0

/* The whole-number tolerance of the substep count (plant/stepper.py). */
#define SUBSTEP_WHOLE_TOLERANCE 1e-9
/* A communication step that would need more RK4 substeps is refused: it is
 * a unit mistake, and the loop would otherwise hang the host. */
#define SUBSTEP_LIMIT 100000000.0

#endif
