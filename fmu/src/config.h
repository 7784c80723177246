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
#define MODEL_GUID "{6d1c2f0e-5a47-4b8e-9a3c-7e2b1d4f9a01}"
/* FMI 3.0's instantiationToken: its own, as its variables differ (time, VR 0).
 * Change whenever the variables of modelDescription3.xml change. */
#define MODEL_INSTANTIATION_TOKEN "{b3e9a7c2-41d8-4f6a-8e15-2c9d0f7a6b32}"

#define N_STATES 4
#define N_EVENT_INDICATORS 0

/* Value references (one namespace for all types, none reused). They start at 1:
 * FMI 3.0 gives 0 to the independent variable time. */
typedef enum {
    VR_Q1 = 1, VR_Q2, VR_DQ1, VR_DQ2,                 /* outputs and states */
    VR_DER_Q1, VR_DER_Q2, VR_DER_DQ1, VR_DER_DQ2,     /* state derivatives  */
    VR_TAU1, VR_TAU2, VR_TAU1_DIST, VR_TAU2_DIST,     /* inputs             */
    VR_M1, VR_M2, VR_L1, VR_L2, VR_J1, VR_J2,         /* parameters         */
    VR_MAX_STEP,
    VR_PASSIVE_JOINT                                   /* Integer parameter  */
} ValueReference;

#define VR_REAL_FIRST VR_Q1
#define VR_REAL_LAST  VR_MAX_STEP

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

/* The whole-number tolerance of the substep count (plant/stepper.py). */
#define SUBSTEP_WHOLE_TOLERANCE 1e-9
/* A communication step that would need more RK4 substeps is refused: it is
 * a unit mistake, and the loop would otherwise hang the host. */
#define SUBSTEP_LIMIT 100000000.0

#endif
