/* AcrobotStartParams: the general two-link acrobot as another tool would export it, for the
 * plant-swap tests. Same physics as modelica/AcrobotCosim/Acrobot.mo (Table I defaults, no
 * friction), but:
 *   - other names: theta_torso, theta_hip, omega_torso, omega_hip, hip_torque, torso_mass, ...
 *   - the states take no start value (outputs, initial="calculated"); the initial state is set
 *     through the parameters theta_torso_0, theta_hip_0, omega_torso_0, omega_hip_0, as
 *     Simulink and many hand-written FMUs do it;
 *   - its own integrator: classical RK4 with n = ceil(h / solver_step) equal sub-steps of the
 *     communication step h (default solver_step 0.25 ms; the project's FMUs use 0.5 ms), the
 *     hip torque held over the step; a step needing more than max_substeps is refused.
 *
 * Equations (Lagrange, M(q) ddq + h = [0, tau]):
 *   m11 = m_a l_u^2 + 2 m_a l_u l_ca cos q_a + m_a l_ca^2 + m_u l_cu^2 + J_u + J_a
 *   m12 = m_a l_ca^2 + m_a l_u l_ca cos q_a + J_a,   m22 = m_a l_ca^2 + J_a
 *   h_u = -m_a l_u l_ca sin q_a (2 dq_u dq_a + dq_a^2) + g (m_a l_ca sin(q_u + q_a) + (m_a l_u + m_u l_cu) sin q_u)
 *   h_a =  m_a l_u l_ca sin q_a dq_u^2 + g m_a l_ca sin(q_u + q_a)
 *   solved by Cramer's rule; momentum_torso = m11 dq_u + m12 dq_a (p_u).
 *
 * Real:    torso_mass (0), leg_mass (1), torso_length (2), torso_com (3), leg_com (4),
 *          torso_inertia (5), leg_inertia (6), gravity (7), theta_torso_0 (8), theta_hip_0 (9),
 *          omega_torso_0 (10), omega_hip_0 (11), solver_step (12): parameters, fixed;
 *          hip_torque (13): input; theta_torso (14), theta_hip (15), omega_torso (16),
 *          omega_hip (17), momentum_torso (18): outputs
 * Integer: max_substeps (0): parameter, fixed
 *
 * x[0] is 1 once initialization is over (the layer zeroes x at instantiate and fmi2Reset):
 * until then the states follow their start parameters, so that outputs read in
 * initialization mode are already the initial state.
 */
#include <math.h>

#include "cs_layer.h"

enum { M_U, M_A, L_U, L_CU, L_CA, J_U, J_A, G, Q_U0, Q_A0, DQ_U0, DQ_A0, SOLVER_STEP, TAU, Q_U, Q_A, DQ_U, DQ_A, P_U };
enum { MAX_SUBSTEPS };

static const VarInfo reals[] = {
    {"torso_mass", PARAMETER, 0}, {"leg_mass", PARAMETER, 0}, {"torso_length", PARAMETER, 0},
    {"torso_com", PARAMETER, 0}, {"leg_com", PARAMETER, 0}, {"torso_inertia", PARAMETER, 0},
    {"leg_inertia", PARAMETER, 0}, {"gravity", PARAMETER, 0},
    {"theta_torso_0", PARAMETER, 0}, {"theta_hip_0", PARAMETER, 0}, {"omega_torso_0", PARAMETER, 0},
    {"omega_hip_0", PARAMETER, 0}, {"solver_step", PARAMETER, 0}, {"hip_torque", INPUT, 0},
    {"theta_torso", OUTPUT, 0}, {"theta_hip", OUTPUT, 0}, {"omega_torso", OUTPUT, 0}, {"omega_hip", OUTPUT, 0},
    {"momentum_torso", OUTPUT, 0},
};
static const VarInfo integers[] = {{"max_substeps", PARAMETER, 0}};

static const double real_start[] = {
    0.2112, 0.1979, 0.148, 0.073, 0.083, 0.00129, 0.00075, 9.81, /* Table I */
    0.0, 0.0, 0.0, 0.0, 0.25e-3, 0.0,
    0.0, 0.0, 0.0, 0.0, 0.0,
};
static const int integer_start[] = {1000000};

static const char *const param_names[] = {"torso_mass", "leg_mass", "torso_length", "torso_com", "leg_com",
                                          "torso_inertia", "leg_inertia", "gravity"};

/* ddq of x = (q_u, q_a, dq_u, dq_a) under hip torque tau: dx = (dq_u, dq_a, ddq_u, ddq_a). */
static void rhs(const double *r, const double x[4], double tau, double dx[4]) {
    double ma = r[M_A], lu = r[L_U], lca = r[L_CA], g = r[G];
    double c = cos(x[1]), s = sin(x[1]), s12 = sin(x[0] + x[1]);
    double m22 = ma * lca * lca + r[J_A];
    double m12 = m22 + ma * lu * lca * c;
    double m11 = ma * lu * lu + 2.0 * ma * lu * lca * c + ma * lca * lca + r[M_U] * r[L_CU] * r[L_CU] + r[J_U] + r[J_A];
    double hu = -ma * lu * lca * s * (2.0 * x[2] * x[3] + x[3] * x[3])
                + g * (ma * lca * s12 + (ma * lu + r[M_U] * r[L_CU]) * sin(x[0]));
    double ha = ma * lu * lca * s * x[2] * x[2] + g * ma * lca * s12;
    double det = m11 * m22 - m12 * m12;
    dx[0] = x[2];
    dx[1] = x[3];
    dx[2] = (-m22 * hu - m12 * (tau - ha)) / det;
    dx[3] = (m11 * (tau - ha) + m12 * hu) / det;
}

static fmi2Status initialize(Instance *c) {
    int k;
    for (k = M_U; k <= G; k++) {
        if (!(c->r[k] > 0.0) && !(k == L_CU || k == L_CA || k == J_U || k == J_A)) {
            log_error(c, "AcrobotStartParams: %s = %g must be > 0", param_names[k], c->r[k]);
            return fmi2Error;
        }
        if (c->r[k] < 0.0) {
            log_error(c, "AcrobotStartParams: %s = %g must be >= 0", param_names[k], c->r[k]);
            return fmi2Error;
        }
    }
    if (!(c->r[SOLVER_STEP] > 0.0)) {
        log_error(c, "AcrobotStartParams: solver_step = %g must be > 0 (seconds)", c->r[SOLVER_STEP]);
        return fmi2Error;
    }
    c->x[0] = 1.0;
    return fmi2OK;
}

static fmi2Status step(Instance *c, double t, double h) {
    double x[4] = {c->r[Q_U], c->r[Q_A], c->r[DQ_U], c->r[DQ_A]}, k1[4], k2[4], k3[4], k4[4], y[4];
    double ratio = h / c->r[SOLVER_STEP], dt, tau = c->r[TAU];
    long n, i;
    int j;
    /* A ratio a rounding above a whole number (0.002 / 0.00025) is that number of sub-steps. */
    n = (long)ceil(ratio * (1.0 - 1e-12));
    if (n < 1) n = 1;
    if (n > c->i[MAX_SUBSTEPS]) {
        log_error(c, "AcrobotStartParams: a step of %g s needs %ld sub-steps of solver_step = %g s, more than "
                  "max_substeps = %d (raise solver_step or max_substeps)", h, n, c->r[SOLVER_STEP], c->i[MAX_SUBSTEPS]);
        return fmi2Error;
    }
    dt = h / (double)n;
    for (i = 0; i < n; i++) {
        rhs(c->r, x, tau, k1);
        for (j = 0; j < 4; j++) y[j] = x[j] + 0.5 * dt * k1[j];
        rhs(c->r, y, tau, k2);
        for (j = 0; j < 4; j++) y[j] = x[j] + 0.5 * dt * k2[j];
        rhs(c->r, y, tau, k3);
        for (j = 0; j < 4; j++) y[j] = x[j] + dt * k3[j];
        rhs(c->r, y, tau, k4);
        for (j = 0; j < 4; j++) x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    for (j = 0; j < 4; j++) {
        if (!isfinite(x[j])) {
            log_error(c, "AcrobotStartParams: the state became non-finite at t = %g", t + h);
            return fmi2Error;
        }
    }
    c->r[Q_U] = x[0];
    c->r[Q_A] = x[1];
    c->r[DQ_U] = x[2];
    c->r[DQ_A] = x[3];
    return fmi2OK;
}

static void calculate(Instance *c) {
    double ma = c->r[M_A], lu = c->r[L_U], lca = c->r[L_CA], cq;
    if (c->x[0] == 0.0) {
        c->r[Q_U] = c->r[Q_U0];
        c->r[Q_A] = c->r[Q_A0];
        c->r[DQ_U] = c->r[DQ_U0];
        c->r[DQ_A] = c->r[DQ_A0];
    }
    cq = cos(c->r[Q_A]);
    c->r[P_U] = (ma * lu * lu + 2.0 * ma * lu * lca * cq + ma * lca * lca + c->r[M_U] * c->r[L_CU] * c->r[L_CU]
                 + c->r[J_U] + c->r[J_A]) * c->r[DQ_U]
                + (ma * lca * lca + ma * lu * lca * cq + c->r[J_A]) * c->r[DQ_A];
}

const Model MODEL = {
    "AcrobotStartParams", "{3f0c8a52-6f1e-4d0b-9a51-2c7d3e8b9f14}",
    19, 1, 0, 0,
    reals, integers, NULL, NULL,
    real_start, integer_start, NULL, NULL,
    NULL, initialize, step, calculate,
};
