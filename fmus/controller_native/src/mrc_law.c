/* The MR-damper control law, a C99 port of fmus/controller/mr_controller_laws.py.
 * See mrc_law.h. Each function names the Python function it ports; the derivations are in
 * fmus/controller/README.md. Expressions keep the Python evaluation order on purpose. */
#include "mrc_law.h"
#include "mrc_damper.h"
#include "mrc_lqg.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MRC_PI 3.141592653589793

/* ---------------------------------------------------------------------------------------- */
/* Python repr(float)                                                                        */
/* ---------------------------------------------------------------------------------------- */
void mrc_repr(double x, char *buf, size_t len) {
    char digits[40], tmp[64];
    int p, exp10, nd, i;
    if (len == 0) return;
    if (isnan(x)) { snprintf(buf, len, "nan"); return; }
    if (isinf(x)) { snprintf(buf, len, x > 0 ? "inf" : "-inf"); return; }
    if (x == 0.0) { snprintf(buf, len, signbit(x) ? "-0.0" : "0.0"); return; }
    /* shortest %.{p-1}e that reads back exactly */
    for (p = 1; p <= 17; p++) {
        snprintf(tmp, sizeof tmp, "%.*e", p - 1, x);
        if (strtod(tmp, NULL) == x) break;
    }
    /* tmp = [-]d[.ddd]e[+-]XX */
    {
        const char *s = tmp;
        char *e;
        int neg = 0;
        if (*s == '-') { neg = 1; s++; }
        nd = 0;
        for (; *s && *s != 'e'; s++) if (*s >= '0' && *s <= '9') digits[nd++] = *s;
        digits[nd] = '\0';
        e = strchr(tmp, 'e');
        exp10 = atoi(e + 1);
        while (nd > 1 && digits[nd - 1] == '0') digits[--nd] = '\0';
        {
            char out[64];
            int o = 0;
            if (neg) out[o++] = '-';
            if (exp10 >= -5 + 1 && exp10 < 16) {       /* Python: fixed if -4 <= exp < 16 */
                if (exp10 < 0) {
                    out[o++] = '0'; out[o++] = '.';
                    for (i = 0; i < -exp10 - 1; i++) out[o++] = '0';
                    for (i = 0; i < nd; i++) out[o++] = digits[i];
                } else {
                    for (i = 0; i <= exp10; i++) out[o++] = i < nd ? digits[i] : '0';
                    out[o++] = '.';
                    if (nd > exp10 + 1) for (i = exp10 + 1; i < nd; i++) out[o++] = digits[i];
                    else out[o++] = '0';
                }
                out[o] = '\0';
            } else {
                out[o++] = digits[0];
                if (nd > 1) {
                    out[o++] = '.';
                    for (i = 1; i < nd; i++) out[o++] = digits[i];
                }
                out[o] = '\0';
                snprintf(out + o, sizeof out - (size_t)o, "e%c%02d", exp10 < 0 ? '-' : '+',
                         exp10 < 0 ? -exp10 : exp10);
            }
            snprintf(buf, len, "%s", out);
        }
    }
}

static int fail(char *msg, size_t len, const char *name, double value, const char *unit,
                const char *rule) {
    char v[40];
    mrc_repr(value, v, sizeof v);
    snprintf(msg, len, "%s = %s%s%s: %s", name, v, unit[0] ? " " : "", unit, rule);
    return 1;
}

/* ---------------------------------------------------------------------------------------- */
/* construction-time helpers                                                                 */
/* ---------------------------------------------------------------------------------------- */
/* theta_from_physical: (sa, s0, s1 a0, s1 + s2, sb) */
static void theta_from_physical(const double p[5], double s1, double out[5]) {
    out[0] = p[0];
    out[1] = p[1];
    out[2] = s1 * p[2];
    out[3] = s1 + p[3];
    out[4] = p[4];
}


/* balanced_coordinate_scale(LuGreParams(sa, s0, s1, s2, sb, a0), v_max, DESIGN_STEP_S) */
static void balanced_scale(const double phys[5], double s1, double v_max, double S[5]) {
    const double dt = MRC_DESIGN_STEP_S;
    double th[5], acc[5] = {0.0, 0.0, 0.0, 0.0, 0.0}, rms[5], ph[5];
    double a0 = phys[2], w = 2.0 * MRC_PI * MRC_BALANCE_FREQUENCY_HZ, v, z = 0.0, sum, f_ref, t;
    long n = lround(1.0 / (MRC_BALANCE_FREQUENCY_HZ * dt)), k;
    int i;
    th[0] = phys[0];
    th[1] = phys[1];
    th[2] = s1 * a0;
    th[3] = s1 + phys[3];
    th[4] = phys[4];
    v = 0.5 * v_max;
    for (k = 0; k < 2 * n; k++) {
        double xd = MRC_BALANCE_AMPLITUDE_M * w * cos(w * (double)k * dt);
        if (k >= n) {
            ph[0] = z;
            ph[1] = z * v;
            ph[2] = -fabs(xd) * z;
            ph[3] = xd;
            ph[4] = xd * v;
            for (i = 0; i < 5; i++) acc[i] += ph[i] * ph[i];
        }
        z = mrc_lugre_z_step(z, xd, a0, dt);
    }
    for (i = 0; i < 5; i++) rms[i] = sqrt(acc[i] / (double)n);
    sum = 0.0;
    for (i = 0; i < 5; i++) {
        t = th[i] * rms[i];
        sum += t * t;
    }
    f_ref = sqrt(sum / 5.0);
    for (i = 0; i < 5; i++) S[i] = f_ref / rms[i];
}

static double max_gamma(const mrc_config *c) {
    double g = c->Gamma_diag[0];
    int i;
    for (i = 1; i < 5; i++) if (c->Gamma_diag[i] > g) g = c->Gamma_diag[i];
    return g;
}

/* step_size_limits: gradient, leakage and reference limits [s] */
static void step_limits(const mrc_law *law, double *grad, double *leak, double *ref) {
    const mrc_config *c = &law->cfg;
    double lam = law->eq6 ? law->trace_max : max_gamma(c);
    int i;
    *grad = lam == 0.0 ? INFINITY : 2.0 / lam;
    if (law->eq6 && c->lambda2 > 0.5) {
        double l1 = c->lambda1, l2 = c->lambda2;
        if (l1 == 0.0) {
            *grad = INFINITY;
        } else {
            double target = 0.5 / l2, lo_y = 0.0, hi_y = 1.0, mid, g;
            while (-expm1(-hi_y) / hi_y > target) hi_y *= 2.0;
            for (i = 0; i < 200; i++) {
                mid = 0.5 * (lo_y + hi_y);
                if (-expm1(-mid) / mid > target) lo_y = mid;
                else hi_y = mid;
            }
            g = lo_y / l1;
            if (g > *grad) *grad = g;
        }
    }
    *leak = c->leakage_per_s == 0.0 ? INFINITY : 1.0 / c->leakage_per_s;
    *ref = 2.0 * c->structure_lower[2 * c->n_stories] / c->kappa_N_s_per_m;
}

int mrc_law_check_step(const mrc_law *law, double h, char *msg, size_t len) {
    double grad, leak, ref;
    char a[40], b[40];
    if (!(isfinite(h) && h > 0.0))
        return fail(msg, len, "communication step h", h, "s", "must be finite and > 0");
    step_limits(law, &grad, &leak, &ref);
    if (!(h < grad)) {
        double prod;
        const char *what;
        if (law->eq6) {
            prod = h * law->trace_max;
            what = "h * sum(identification.Gamma) (the trace cap of eq 6)";
        } else {
            prod = h * max_gamma(&law->cfg);
            what = "h * max(identification.Gamma)";
        }
        mrc_repr(prod, a, sizeof a);
        mrc_repr(grad, b, sizeof b);
        {
            char rule[400];
            snprintf(rule, sizeof rule, "too large for the normalised gradient law: %s = %s must "
                     "be < 2 (discrete stability of eq 5; limit h < %s s). Reduce identification.Gamma or "
                     "the step", what, a, b);
            return fail(msg, len, "communication step h", h, "s", rule);
        }
    }
    if (!(h < leak)) {
        char rule[400];
        mrc_repr(h * law->cfg.leakage_per_s, a, sizeof a);
        mrc_repr(leak, b, sizeof b);
        snprintf(rule, sizeof rule, "too large for the leakage: h * identification.leakage = %s must be "
                 "< 1 (the leakage factor 1 - h sigma must stay in (0, 1]; limit h < %s s). "
                 "Reduce identification.leakage or the step", a, b);
        return fail(msg, len, "communication step h", h, "s", rule);
    }
    if (!(h < ref)) {
        char rule[300];
        mrc_repr(ref, b, sizeof b);
        snprintf(rule, sizeof rule, "too large for the reference controller: h * reference.kappa must "
                 "be < 2 structure_lower[%d] (limit h < %s s). Reduce reference.kappa or the step",
                 2 * law->n + 1, b);
        return fail(msg, len, "communication step h", h, "s", rule);
    }
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
/* construction                                                                              */
/* ---------------------------------------------------------------------------------------- */
static const char *DAMPER_NAMES[5] = {"sigma_a", "sigma_0", "a0", "sigma_2", "sigma_b"};
static const char *DAMPER_UNITS[5] = {"N/m", "N/(m.V)", "1/m", "N.s/m", "N.s/(m.V)"};
/* unit of theta_S entry i = (K_j1..K_jN, C_j1..C_jN, M_jj) */
static const char *struct_unit(int n, int i) { return i < n ? "N/m" : (i < 2 * n ? "N.s/m" : "kg"); }

/* the strategies with the Kalman estimate (mr_controller_laws.KALMAN_STRATEGIES) */
static int kalman_strategy(int strategy) {
    return strategy == MRC_STRATEGY_CLIPPED_OPTIMAL || strategy == MRC_STRATEGY_LYAPUNOV;
}

/* the fused per-step matrix of the strategy for the step h, into law->G */
static int gain_matrix(mrc_law *law, double h, char *msg, size_t len) {
    const mrc_config *c = &law->cfg;
    mrc_lqg_building b;
    b.n = law->n;
    b.mass = c->nominal_mass;
    b.stiffness = c->nominal_stiffness;
    b.damping = c->nominal_damping;
    b.nd = law->nd;
    b.stories = law->stories;
    b.own = law->own;
    if (law->strategy == MRC_STRATEGY_LYAPUNOV)
        return mrc_lqg_building_lyapunov_gain_matrix(&b, c->lyapunov_displacement_weight,
                                                     c->lqg_ground_accel_intensity, c->lqg_accel_noise_intensity,
                                                     c->lqg_disp_noise_intensity, h, law->G, msg, len);
    return mrc_lqg_building_gain_matrix(&b, c->lqg_accel_weight, c->lqg_force_weight,
                                        c->lqg_ground_accel_intensity, c->lqg_accel_noise_intensity,
                                        c->lqg_disp_noise_intensity, h, c->lqg_regulated_floor, law->G,
                                        msg, len);
}

void mrc_law_reset_state(mrc_law *law) {
    mrc_state *s = &law->st;
    int i, j;
    memset(s, 0, sizeof *s);
    theta_from_physical(law->cfg.damper_initial, law->cfg.sigma_1_N_s_per_m, s->th);
    for (i = 0; i < 5; i++) {
        for (j = 0; j < 5; j++) s->gam[i][j] = 0.0;
        s->gam[i][i] = law->cfg.Gamma_diag[i];
        s->gdiag[i] = law->cfg.Gamma_diag[i];
    }
    for (i = 0; i < 2 * law->n + 1; i++) s->ths[i] = law->cfg.structure_initial[i];
    if (law->xhat) for (i = 0; i < 2 * law->n; i++) law->xhat[i] = 0.0;
}

int mrc_law_init(mrc_law *law, const mrc_config *cfg, char *msg, size_t len) {
    int i, n;
    double s1;
    char rule[200], b1[40], b2[40];
    memset(law, 0, sizeof *law);
    law->cfg = *cfg;
    msg[0] = '\0';
    n = cfg->n_stories;
    if (n < 1 || n > MRC_MAX_STORIES)
        return fail(msg, len, "n_stories", (double)n, "", "must be an integer in 1 .. 200");
    if (cfg->strategy < MRC_STRATEGY_PASSIVE || cfg->strategy > MRC_STRATEGY_MODULATED_HOMOGENEOUS_FRICTION)
        return fail(msg, len, "strategy", cfg->strategy, "", "must be one of 1 .. 7");
    s1 = cfg->sigma_1_N_s_per_m;
    if (!(cfg->observer_gain_L <= 1.0 / s1)) {
        mrc_repr(1.0 / s1, b1, sizeof b1);
        snprintf(rule, sizeof rule, "must satisfy 0 <= identification.L <= 1/identification.sigma_1 = %s (paper "
                 "eq 4: the observer error rate a0|x'|(1 - L s1) + L(sa + s0 v) must stay >= 0)", b1);
        return fail(msg, len, "identification.L", cfg->observer_gain_L, "m/(N.s)", rule);
    }
    /* the damper's story and the system's damper stories (ControllerConfig's order of checks) */
    law->nd = 0;
    for (i = 0; i < n; i++) {
        if (cfg->system_damper[i] != 0 && cfg->system_damper[i] != 1) {
            snprintf(msg, len, "system.damper[%d] = %d: must be 0 or 1", i + 1, cfg->system_damper[i]);
            return 1;
        }
        if (cfg->system_damper[i] == 1) law->stories[law->nd++] = i + 1;
    }
    if (cfg->damper_story < 1 || cfg->damper_story > n) {
        snprintf(msg, len, "damper_story = %d: must be an integer from 1 to %d (the number of stories)",
                 cfg->damper_story, n);
        return 1;
    }
    law->own = -1;
    for (i = 0; i < law->nd; i++)
        if (law->stories[i] == cfg->damper_story) law->own = i;
    if (law->own < 0) {
        char v[2000];
        size_t k = 0;
        v[k++] = '(';
        for (i = 0; i < law->nd && k + 16 < sizeof v; i++)
            k += (size_t)snprintf(v + k, sizeof v - k, i ? ", %d" : "%d", law->stories[i]);
        snprintf(v + k, sizeof v - k, law->nd == 1 ? ",)" : ")");
        snprintf(msg, len, "system.damper[1] .. system.damper[%d] = %s: must contain damper_story = %d "
                 "(this damper's story)", n, v, cfg->damper_story);
        return 1;
    }
    law->j = cfg->damper_story - 1;
    if (cfg->strategy == MRC_STRATEGY_ADAPTIVE) {
        for (i = 0; i < n; i++) {
            double m = cfg->nominal_mass[(size_t)law->j * (size_t)n + (size_t)i];
            if (i != law->j && m != 0.0) {
                char name[60];
                snprintf(name, sizeof name, "nominal.mass_matrix[%d,%d]", law->j + 1, i + 1);
                snprintf(rule, sizeof rule, "must be 0 for the adaptive strategy (the reference controller of "
                         "story %d needs a diagonal mass row %d; fmus/controller/README.md section 6)",
                         law->j + 1, law->j + 1);
                return fail(msg, len, name, m, "kg", rule);
            }
        }
    }
    for (i = 0; i < 2 * n + 1; i++) {
        double e = cfg->structure_initial[i], lo = cfg->structure_lower[i], hi = cfg->structure_upper[i];
        if (!(lo <= e && e <= hi)) {
            char name[40];
            mrc_repr(lo, b1, sizeof b1);
            mrc_repr(hi, b2, sizeof b2);
            snprintf(name, sizeof name, "structure_initial[%d]", i + 1);
            snprintf(rule, sizeof rule, "must lie within the bounds structure_lower[%d] .. "
                     "structure_upper[%d] = [%s, %s]", i + 1, i + 1, b1, b2);
            return fail(msg, len, name, e, struct_unit(n, i), rule);
        }
    }
    for (i = 0; i < 5; i++) {
        double e = cfg->damper_initial[i], lo = cfg->damper_lower[i], hi = cfg->damper_upper[i];
        if (!(lo <= e && e <= hi)) {
            char name[40];
            mrc_repr(lo, b1, sizeof b1);
            mrc_repr(hi, b2, sizeof b2);
            snprintf(name, sizeof name, "damper_initial.%s", DAMPER_NAMES[i]);
            snprintf(rule, sizeof rule, "must lie within the bounds damper_lower.%s .. "
                     "damper_upper.%s = [%s, %s]", DAMPER_NAMES[i], DAMPER_NAMES[i], b1, b2);
            return fail(msg, len, name, e, DAMPER_UNITS[i], rule);
        }
    }
    law->n = n;
    law->strategy = cfg->strategy;
    law->vmax = cfg->v_max_V;
    law->v_passive = cfg->v_max_V < cfg->passive_voltage_V ? cfg->v_max_V : cfg->passive_voltage_V;
    law->s1 = s1;
    law->inv_s1 = 1.0 / s1;
    law->L = cfg->observer_gain_L;
    law->mu = cfg->mu;
    law->delta = cfg->delta;
    balanced_scale(cfg->damper_initial, s1, cfg->v_max_V, law->S);
    law->sens = cfg->a0_sensitivity ? 1 : 0;
    law->wmax = 2.0 / (cfg->damper_lower[2] * cfg->damper_lower[2]);
    theta_from_physical(cfg->damper_lower, s1, law->lo);
    theta_from_physical(cfg->damper_upper, s1, law->hi);
    law->zmax = 1.0 / cfg->damper_lower[2];
    law->eq6 = cfg->lambda1 > 0.0 || cfg->lambda2 > 0.0;
    law->l1 = cfg->lambda1;
    law->l2 = cfg->lambda2;
    law->trace_max = 0.0;
    for (i = 0; i < 5; i++) law->trace_max += cfg->Gamma_diag[i];
    law->d0 = cfg->dead_zone_N;
    law->sigma = cfg->leakage_per_s;
    theta_from_physical(cfg->damper_initial, s1, law->th0);
    law->gm = cfg->gain_margin;
    law->g_cap = 2.0 * cfg->gain_margin;
    law->a_ref = 2.0 * cfg->zeta * cfg->omega_rad_per_s;
    law->w2 = cfg->omega_rad_per_s * cfg->omega_rad_per_s; /* Python: omega * omega */
    law->kappa = cfg->kappa_N_s_per_m;
    for (i = 0; i < 2 * n + 1; i++) {
        law->P[i] = cfg->P_diag[i];
        law->slo[i] = cfg->structure_lower[i];
        law->shi[i] = cfg->structure_upper[i];
    }
    law->xr = cfg->max_abs_displacement_m;
    law->vr = cfg->max_abs_velocity_m_per_s;
    law->ar = cfg->max_abs_accel_m_per_s2;
    law->fr = cfg->max_abs_force_N;
    law->wc = cfg->ground_velocity_cutoff_rad_per_s;
    law->g_fr = cfg->friction_gain_N_per_m;
    law->G = NULL;
    law->xhat = NULL;
    law->wvec = NULL;
    law->ovec = NULL;
    law->gemv = NULL;
    law->G_dt = 0.0;
    if (kalman_strategy(law->strategy)) {
        size_t ng = (size_t)(1 + 2 * n) * (size_t)(3 * n + 2 * law->nd);
        law->G = (double *)calloc(ng, sizeof(double));
        law->xhat = (double *)calloc((size_t)(2 * n), sizeof(double));
        law->wvec = (double *)calloc((size_t)(3 * n + 2 * law->nd), sizeof(double));
        law->ovec = (double *)calloc((size_t)(1 + 2 * n), sizeof(double));
        if (!law->G || !law->xhat || !law->wvec || !law->ovec) {
            mrc_law_free(law);
            snprintf(msg, len, "out of memory for the clipped-optimal design");
            return 1;
        }
        /* design once at the default step: an unusable design fails at initialisation */
        if (gain_matrix(law, MRC_DESIGN_STEP_S, msg, len) != 0) {
            char reason[300];
            snprintf(reason, sizeof reason, "%s", msg);
            snprintf(msg, len, "%s design failed: %s",
                     law->strategy == MRC_STRATEGY_LYAPUNOV ? "Lyapunov" : "clipped-optimal", reason);
            mrc_law_free(law);
            return 1;
        }
        law->G_dt = MRC_DESIGN_STEP_S;
    }
    mrc_law_reset_state(law);
    return 0;
}

void mrc_law_free(mrc_law *law) {
    free(law->G);
    free(law->xhat);
    free(law->wvec);
    free(law->ovec);
    law->G = law->xhat = law->wvec = law->ovec = NULL;
}

/* ---------------------------------------------------------------------------------------- */
/* the step                                                                                  */
/* ---------------------------------------------------------------------------------------- */
/* same_design_step (mr_controller_laws.py): a gain designed for designed_s (0: none) serves the
 * step h when |h - designed_s| <= DESIGN_STEP_RTOL designed_s (a master's clock jitter) */
#define MRC_DESIGN_STEP_RTOL 1e-9
static int same_design_step(double designed_s, double h) {
    return designed_s > 0.0 && fabs(h - designed_s) <= MRC_DESIGN_STEP_RTOL * designed_s;
}

static int set_dt(mrc_law *law, double h, char *msg, size_t len) {
    double a = law->a_ref;
    if (mrc_law_check_step(law, h, msg, len)) return 1;
    if (law->G && !same_design_step(law->G_dt, h)) {
        if (gain_matrix(law, h, msg, len) != 0) {
            law->G_dt = 0.0; /* G is left as it was, marked stale: redesigned at the next step */
            return 1;
        }
        law->G_dt = h;
    }
    law->st.E_ref = exp(-a * h);
    law->st.G_ref = -expm1(-a * h) / a;
    law->st.E_g = exp(-law->wc * h);
    law->st.G_g = -expm1(-law->wc * h) / law->wc;
    law->st.dt = h;
    return 0;
}

static double sat(mrc_law *law, double v, double rng) {
    if (-rng <= v && v <= rng) return v;
    law->st.saturation_count += 1;
    return v > 0.0 ? rng : -rng;
}

/* observer_z_step */
static double observer_z_step(double z, double xd, double a0, double L_eps, double dt) {
    double u = xd - L_eps, c = a0 * fabs(xd), y = c * dt;
    if (y > 1e-8) return z + (u / c - z) * -expm1(-y);
    return z + (u - c * z) * dt * (1.0 - 0.5 * y);
}

/* observer_sensitivity_step */
static double observer_sensitivity_step(double w, double z, double xd, double a0, double L_eps,
                                        double dt) {
    double ax = fabs(xd), c = a0 * ax, y = c * dt;
    if (y > 1e-8) {
        double e = exp(-y), zs = (xd - L_eps) / c;
        return w * e - zs / a0 * (1.0 - e) + (zs - z) * dt * ax * e;
    }
    return w * (1.0 - y) - ax * z * dt;
}

/* MRControllerLaw._L_eff */
static double L_eff(const mrc_law *law, double h) {
    double L = law->L;
    if (L > 0.0) {
        double g0h = (law->st.th[0] + law->st.th[1] * law->st.v_prev) * h;
        if (L * g0h > 1.0) return 1.0 / g0h;
    }
    return L;
}

static double clampd(double t, double lo, double hi) {
    return t < lo ? lo : (t > hi ? hi : t);
}

/* MRControllerLaw._update_gamma: returns Gamma_k+1 psi in out[5] */
static void update_gamma(mrc_law *law, const double gp[5], const double psi[5], double N2,
                         double h, double out[5]) {
    double l1 = law->l1, l2 = law->l2, h1, grow, b, pgp, den, coef, tr, post;
    double (*G)[5] = law->st.gam;
    int i, j;
    h1 = l1 == 0.0 ? h : -expm1(-l1 * h) / l1;
    grow = exp(l1 * h);
    b = l2 * h1 * grow / N2;
    pgp = gp[0] * psi[0] + gp[1] * psi[1] + gp[2] * psi[2] + gp[3] * psi[3] + gp[4] * psi[4];
    den = 1.0 + b * pgp;
    coef = b / den;
    tr = 0.0;
    for (i = 0; i < 5; i++) {
        double gi = gp[i];
        for (j = 0; j < 5; j++) G[i][j] = grow * (G[i][j] - coef * gi * gp[j]);
        tr += G[i][i];
    }
    post = grow / den;
    if (tr > law->trace_max) {
        double sc = law->trace_max / tr;
        post *= sc;
        for (i = 0; i < 5; i++)
            for (j = 0; j < 5; j++) G[i][j] *= sc;
    }
    for (i = 0; i < 5; i++) out[i] = post * gp[i];
}

/* MRControllerLaw._id_advance */
static void id_advance(mrc_law *law, double xd, double eps, double h) {
    mrc_state *s = &law->st;
    double z = s->z, v0 = s->v_prev, *th = s->th;
    double t1 = th[0], t2 = th[1], t3 = th[2], a0 = t3 * law->inv_s1, axd = fabs(xd);
    double p1, p2, p3, p4, p5, L_eps, zn, a[5], N2, e, k, g[5], d;
    int i;
    p1 = z;
    p2 = z * v0;
    p3 = -axd * z;
    if (law->sens) p3 += (t1 + t2 * v0 - t3 * axd) * s->w * law->inv_s1;
    p4 = xd;
    p5 = xd * v0;
    L_eps = L_eff(law, h) * eps;
    if (law->sens) {
        double wn = observer_sensitivity_step(s->w, z, xd, a0, L_eps, h), wm = law->wmax;
        s->w = wn > wm ? wm : (wn < -wm ? -wm : wn);
    }
    zn = observer_z_step(z, xd, a0, L_eps, h);
    s->z = zn > law->zmax ? law->zmax : (zn < -law->zmax ? -law->zmax : zn);

    a[0] = law->S[0] * p1;
    a[1] = law->S[1] * p2;
    a[2] = law->S[2] * p3;
    a[3] = law->S[3] * p4;
    a[4] = law->S[4] * p5;
    N2 = law->mu + (a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3] + a[4] * a[4]);
    /* dead zone: the update is driven by eps_d (the observer above used the raw eps) */
    if (law->d0 > 0.0) {
        double d0 = law->d0;
        e = eps > d0 ? eps - d0 : (eps < -d0 ? eps + d0 : 0.0);
    } else {
        e = eps;
    }
    k = h * e / N2;
    if (!law->eq6) {
        for (i = 0; i < 5; i++) g[i] = s->gdiag[i] * a[i];
    } else {
        double gp[5];
        for (i = 0; i < 5; i++)
            gp[i] = s->gam[i][0] * a[0] + s->gam[i][1] * a[1] + s->gam[i][2] * a[2]
                    + s->gam[i][3] * a[3] + s->gam[i][4] * a[4];
        update_gamma(law, gp, a, N2, h, g);
    }
    if (law->gm < 1.0) {
        /* gain margin: the per-step normalised gain h psi^T Gamma psi / N^2 capped at 2 gm */
        double gk = h * (a[0] * g[0] + a[1] * g[1] + a[2] * g[2] + a[3] * g[3] + a[4] * g[4]) / N2;
        double cap = law->g_cap;
        if (gk > cap) k *= cap / gk;
    }
    if (law->sigma > 0.0) {
        /* leakage toward th0, before the projection */
        double hs = h * law->sigma;
        for (i = 0; i < 5; i++) {
            d = law->S[i] * g[i];
            th[i] = clampd(th[i] - k * d - hs * (th[i] - law->th0[i]), law->lo[i], law->hi[i]);
        }
        return;
    }
    for (i = 0; i < 5; i++) {
        d = law->S[i] * g[i];
        th[i] = clampd(th[i] - k * d, law->lo[i], law->hi[i]);
    }
}

int mrc_law_step(mrc_law *law, const double *xin, const double *vin, double xg, double f,
                 const double *accel, const double *other, double h, char *msg, size_t len) {
    mrc_state *s = &law->st;
    const double xr = law->xr, vr = law->vr, ar = law->ar, fr = law->fr;
    const int n = law->n, j = law->j;
    double z, fhat, eps, L_eps, q, xi, ph5, fc, v, *ths = s->ths, *th = s->th;
    double x[MRC_MAX_STORIES], vel[MRC_MAX_STORIES], fo[MRC_MAX_STORIES], x1, xd, xj, vj;
    int i;
    /* the step size first, so that a rejected step changes nothing */
    if (h != s->dt || (law->G && !same_design_step(law->G_dt, h))) {
        if (set_dt(law, h, msg, len)) return 1;
    }
    /* the sensor ranges, in MRControllerLaw.step's order */
    for (i = 0; i < n; i++) x[i] = (-xr <= xin[i] && xin[i] <= xr) ? xin[i] : sat(law, xin[i], xr);
    for (i = 0; i < n; i++) vel[i] = (-vr <= vin[i] && vin[i] <= vr) ? vin[i] : sat(law, vin[i], vr);
    if (!(-ar <= xg && xg <= ar)) xg = sat(law, xg, ar);
    if (!(-fr <= f && f <= fr)) f = sat(law, f, fr);
    for (i = 0; i < n; i++) fo[i] = (-fr <= other[i] && other[i] <= fr) ? other[i] : sat(law, other[i], fr);
    if (kalman_strategy(law->strategy)) {
        double *w = law->wvec;
        for (i = 0; i < n; i++) {
            double a = accel[i];
            w[2 * n + i] = (-ar <= a && a <= ar) ? a : sat(law, a, ar);
        }
    } else {
        for (i = 0; i < n; i++) {
            double a = accel[i];
            if (!(-ar <= a && a <= ar)) (void)sat(law, a, ar);
        }
    }
    /* the damper's story j: floor j's motion, the stroke (drift) and its velocity */
    xj = x[j];
    vj = vel[j];
    if (j == 0) {
        x1 = xj;
        xd = vj;
    } else {
        x1 = xj - x[j - 1];
        xd = vj - vel[j - 1];
    }

    /* identification error at t_k with v_k-1 (MRControllerLaw._id_error) */
    z = s->z;
    {
        double v0 = s->v_prev;
        fhat = (th[0] + th[1] * v0) * z - th[2] * fabs(xd) * z + (th[3] + th[4] * v0) * xd;
        eps = fhat - f;
    }
    L_eps = L_eff(law, h) * eps;

    /* reference controller */
    q = s->q;
    xi = vj + q;
    ph5 = law->a_ref * q - law->w2 * xj;
    if (law->strategy == MRC_STRATEGY_ADAPTIVE) {
        double f0, qq, d, vc, c, t, acc_s, phi;
        /* phi_S = (x_1..x_N, x_1'..x_N', 2 zeta w q - w^2 x_j), summed left to right */
        acc_s = ths[0] * x[0];
        for (i = 1; i < n; i++) acc_s += ths[i] * x[i];
        for (i = 0; i < n; i++) acc_s += ths[n + i] * vel[i];
        acc_s += ths[2 * n] * ph5;
        fc = law->kappa * xi - acc_s + (j + 1 < n ? fo[j + 1] : 0.0);
        /* inverse_voltage */
        {
            double axz = fabs(xd) * z;
            f0 = th[0] * z - th[2] * axz + th[3] * xd - law->s1 * L_eps;
            qq = th[1] * z + th[4] * xd;
            if (qq >= law->delta || qq <= -law->delta) d = qq;
            else d = qq < 0.0 ? -law->delta : law->delta;
            vc = (fc - f0) / d;
            v = vc <= 0.0 ? 0.0 : (vc >= law->vmax ? law->vmax : vc);
        }
        /* adaptation eq 13 (explicit Euler) + projection */
        c = h * xi;
        for (i = 0; i < 2 * n + 1; i++) {
            phi = i < n ? x[i] : (i < 2 * n ? vel[i - n] : ph5);
            t = ths[i] - c * law->P[i] * phi;
            ths[i] = clampd(t, law->slo[i], law->shi[i]);
        }
    } else if (kalman_strategy(law->strategy)) {
        double *w = law->wvec, *G = law->G;
        const int n2 = 2 * n, nd = law->nd, nc = 3 * n + 2 * nd, b = n2 + n;
        int r, col;
        for (i = 0; i < n2; i++) w[i] = law->xhat[i];
        for (r = 0; r < nd; r++) { /* the drift and the force of every damper story */
            const int st = law->stories[r];
            w[b + r] = st == 1 ? x[0] : x[st - 1] - x[st - 2];
            w[b + nd + r] = st - 1 == j ? f : fo[st - 1];
        }
        if (law->gemv) {
            law->gemv(101, 111, (long long)(1 + n2), (long long)nc, 1.0, G, (long long)nc, w, 1,
                      0.0, law->ovec, 1);
            fc = law->ovec[0];
            for (r = 1; r <= n2; r++) law->xhat[r - 1] = law->ovec[r];
        } else {
            fc = 0.0;
            for (col = 0; col < nc; col++) fc += G[col] * w[col];
            for (r = 1; r <= n2; r++) {
                double acc = 0.0;
                const double *row = G + (size_t)r * (size_t)nc;
                for (col = 0; col < nc; col++) acc += row[col] * w[col];
                law->xhat[r - 1] = acc;
            }
        }
        if (law->strategy == MRC_STRATEGY_CLIPPED_OPTIMAL) {
            v = (fc - f) * f > 0.0 ? law->vmax : 0.0;
        } else { /* Lyapunov: fc = -B^T P s_hat_k|k */
            v = fc * f > 0.0 ? law->vmax : 0.0;
            fc = 0.0;
        }
    } else if (law->strategy == MRC_STRATEGY_DECENTRALIZED_BANG_BANG) {
        fc = 0.0;
        v = (vj + s->ug) * f > 0.0 ? law->vmax : 0.0; /* the absolute velocity of floor j */
    } else if (law->strategy == MRC_STRATEGY_MAXIMUM_ENERGY_DISSIPATION) {
        fc = 0.0;
        v = xd * f > 0.0 ? law->vmax : 0.0;
    } else if (law->strategy == MRC_STRATEGY_MODULATED_HOMOGENEOUS_FRICTION) {
        if (xd * s->xd_prev <= 0.0) s->peak = x1;
        fc = law->g_fr * fabs(s->peak);
        v = fc > fabs(f) ? law->vmax : 0.0;
    } else {
        fc = 0.0;
        v = law->v_passive;
    }
    s->q = q * s->E_ref + (law->w2 * xj + xg) * s->G_ref;
    s->ug = s->ug * s->E_g + xg * s->G_g;
    s->xd_prev = xd;

    id_advance(law, xd, eps, h);

    s->v_prev = v;
    s->voltage_V = v;
    s->command_force_N = fc;
    s->estimated_force_N = fhat;
    s->identification_error_N = eps;
    s->z_hat_m = z;
    s->xi_m_per_s = xi;
    return 0;
}

void mrc_law_damper_estimates(const mrc_law *law, double out[5]) {
    const double *t = law->st.th;
    out[0] = t[0];
    out[1] = t[1];
    out[2] = t[2] / law->s1;
    out[3] = t[3] - law->s1;
    out[4] = t[4];
}

/* ---------------------------------------------------------------------------------------- */
/* state copy                                                                                */
/* ---------------------------------------------------------------------------------------- */
#define MRC_STATE_FIXED 3 + 5 + 25 + 5 + 1 + 6 + 1 + 3 + 5

size_t mrc_law_state_size(const mrc_law *law) {
    return (size_t)(MRC_STATE_FIXED) + (size_t)(2 * law->n + 1) + (law->xhat ? (size_t)(2 * law->n) : 0u);
}

void mrc_law_state_save(const mrc_law *law, double *o) {
    const mrc_state *s = &law->st;
    int i, j, k = 0;
    o[k++] = s->v_prev;
    o[k++] = s->z;
    o[k++] = s->w;
    for (i = 0; i < 5; i++) o[k++] = s->th[i];
    for (i = 0; i < 5; i++) for (j = 0; j < 5; j++) o[k++] = s->gam[i][j];
    for (i = 0; i < 5; i++) o[k++] = s->gdiag[i];
    o[k++] = s->q;
    for (i = 0; i < 2 * law->n + 1; i++) o[k++] = s->ths[i];
    o[k++] = s->command_force_N;
    o[k++] = s->estimated_force_N;
    o[k++] = s->identification_error_N;
    o[k++] = s->z_hat_m;
    o[k++] = s->xi_m_per_s;
    o[k++] = s->voltage_V;
    o[k++] = (double)s->saturation_count;
    o[k++] = s->dt;
    o[k++] = s->E_ref;
    o[k++] = s->G_ref;
    o[k++] = s->ug;
    o[k++] = s->peak;
    o[k++] = s->xd_prev;
    o[k++] = s->E_g;
    o[k++] = s->G_g;
    if (law->xhat) for (i = 0; i < 2 * law->n; i++) o[k++] = law->xhat[i];
}

void mrc_law_state_load(mrc_law *law, const double *o) {
    mrc_state *s = &law->st;
    int i, j, k = 0;
    s->v_prev = o[k++];
    s->z = o[k++];
    s->w = o[k++];
    for (i = 0; i < 5; i++) s->th[i] = o[k++];
    for (i = 0; i < 5; i++) for (j = 0; j < 5; j++) s->gam[i][j] = o[k++];
    for (i = 0; i < 5; i++) s->gdiag[i] = o[k++];
    s->q = o[k++];
    for (i = 0; i < 2 * law->n + 1; i++) s->ths[i] = o[k++];
    s->command_force_N = o[k++];
    s->estimated_force_N = o[k++];
    s->identification_error_N = o[k++];
    s->z_hat_m = o[k++];
    s->xi_m_per_s = o[k++];
    s->voltage_V = o[k++];
    s->saturation_count = (long)o[k++];
    s->dt = o[k++];
    s->E_ref = o[k++];
    s->G_ref = o[k++];
    s->ug = o[k++];
    s->peak = o[k++];
    s->xd_prev = o[k++];
    s->E_g = o[k++];
    s->G_g = o[k++];
    if (law->xhat) for (i = 0; i < 2 * law->n; i++) law->xhat[i] = o[k++];
}
