/* The MR-damper control law of MRControllerNative.fmu: a C99 port of
 * fmus/controller/mr_controller_laws.py (ControllerConfig, MRControllerLaw).
 *
 * The two implementations are kept in step by tests/c/test_native_controller.py, which feeds
 * both FMUs the same inputs and compares every output. The per-step arithmetic here follows the
 * Python code operation for operation (same order of additions and multiplications, the same
 * libm functions exp/expm1), so that on the same platform the adaptive strategy reproduces the
 * Python build bit for bit; the clipped-optimal gains come from mrc_lqg.c (a second
 * implementation of the Riccati design), which agrees with scipy's to 1e-13 of the largest
 * gain at the default design (4e-12 at h = 0.1 ms, 4e-11 for 50 stories; tests/c/test_native_lqg.py).
 *
 * No dependency beyond the C standard library. No global state: one mrc_law per FMU instance.
 */
#ifndef MRC_LAW_H
#define MRC_LAW_H

#include <stddef.h>

/* Largest number of floors (mrc_lqg.c's limit) and of theta_S entries, 2N + 1. */
#define MRC_MAX_STORIES 200
#define MRC_MAX_THETA (2 * MRC_MAX_STORIES + 1)

/* BEGIN GENERATED: law constants (mr-cosim docs) */
/* from fmus/controller/mr_controller_laws.py: STRATEGIES and the constants of balanced_coordinate_scale */
#define MRC_STRATEGY_PASSIVE 1
#define MRC_STRATEGY_ADAPTIVE 2
#define MRC_STRATEGY_CLIPPED_OPTIMAL 3
#define MRC_STRATEGY_LYAPUNOV 4
#define MRC_STRATEGY_DECENTRALIZED_BANG_BANG 5
#define MRC_STRATEGY_MAXIMUM_ENERGY_DISSIPATION 6
#define MRC_STRATEGY_MODULATED_HOMOGENEOUS_FRICTION 7
#define MRC_STRATEGY_DEFAULT 2
#define MRC_DESIGN_STEP_S 0.001
#define MRC_BALANCE_AMPLITUDE_M 0.015
#define MRC_BALANCE_FREQUENCY_HZ 2.5
/* END GENERATED: law constants */

/* Every setting of the law: the fields of ControllerConfig that the FMU exposes. */
typedef struct {
    int strategy;
    int a0_sensitivity;               /* 0 or 1 */
    double passive_voltage_V;
    double v_max_V;
    double zeta;
    double omega_rad_per_s;
    double kappa_N_s_per_m;
    double lambda1;
    double lambda2;
    double mu;
    double observer_gain_L;
    double sigma_1_N_s_per_m;
    double delta;
    double dead_zone_N;               /* robust modifications of eq 5, off at 0, 0, 1 */
    double leakage_per_s;
    double gain_margin;
    double lqg_accel_weight;
    double lqg_force_weight;
    double lqg_ground_accel_intensity;
    double lqg_accel_noise_intensity;
    double lqg_disp_noise_intensity;
    int lqg_regulated_floor;          /* 0: every floor's acceleration weighted, k: floor k only */
    double max_abs_displacement_m;
    double max_abs_velocity_m_per_s;
    double max_abs_accel_m_per_s2;
    double max_abs_force_N;
    double lyapunov_displacement_weight;       /* Lyapunov: Q = blockdiag(w K, M) */
    double ground_velocity_cutoff_rad_per_s;   /* decentralized bang-bang: leaky integral corner */
    double friction_gain_N_per_m;              /* modulated homogeneous friction: g */
    double Gamma_diag[5];
    double damper_initial[5];         /* (sa, s0, a0, s2, sb) */
    double damper_lower[5];
    double damper_upper[5];
    int n_stories;
    /* theta_S = (K_j1..K_jN, C_j1..C_jN, M_jj) of the damper's story j: 2N + 1 values each,
       owned by the caller (read at mrc_law_init and mrc_law_reset_state) */
    const double *P_diag;
    const double *structure_initial;
    const double *structure_lower;
    const double *structure_upper;
    /* the nominal building, N x N row-major each, owned by the caller for the law's lifetime */
    const double *nominal_mass;
    const double *nominal_stiffness;
    const double *nominal_damping;
    int damper_story;                 /* j, 1..N */
    const int *system_damper;         /* N flags (0/1): the stories with a damper */
} mrc_config;

/* The evolving state (what fmi2GetFMUstate saves besides the variables). */
typedef struct {
    double v_prev, z, w;
    double th[5];
    double gam[5][5];
    double gdiag[5];
    double q;
    double ths[MRC_MAX_THETA];
    double command_force_N, estimated_force_N, identification_error_N, z_hat_m, xi_m_per_s,
        voltage_V;
    long saturation_count;
    double dt;                        /* step of the per-dt cache; 0 = none yet */
    double E_ref, G_ref;
    double ug;                        /* ground-velocity estimate (decentralized bang-bang) */
    double peak;                      /* P[x1] (modulated homogeneous friction) */
    double xd_prev;                   /* stroke velocity of the previous sample */
    double E_g, G_g;                  /* per-dt factors of the leaky integral */
} mrc_state;

/* Optional matrix-vector product y = A x (A row-major m x n), with the signature of the CBLAS
 * cblas_dgemv of 64-bit-integer builds (order 101 = row-major, trans 111 = no transpose). NULL
 * (the FMU): plain loops. The compiled closed loop of the master
 * (cosim/master/backends/compiled.py) sets it to the BLAS numpy uses, so that the clipped-optimal
 * product rounds as numpy.dot does in the Python build. */
typedef void (*mrc_dgemv64_fn)(int order, int trans, long long m, long long n, double alpha,
                               const double *a, long long lda, const double *x, long long incx,
                               double beta, double *y, long long incy);

typedef struct {
    mrc_config cfg;
    int n;                            /* n_stories */
    /* constants (MRControllerLaw.__init__) */
    double vmax, v_passive, s1, inv_s1, L, mu, delta, S[5], wmax, lo[5], hi[5], zmax;
    int eq6, sens, strategy;
    double l1, l2, trace_max, a_ref, w2, kappa, P[MRC_MAX_THETA], slo[MRC_MAX_THETA], shi[MRC_MAX_THETA];
    int j;                            /* the damper's story, 0-based */
    int nd, own;                      /* number of damper stories, this damper's position among them */
    int stories[MRC_MAX_STORIES];     /* the damper stories (1-based, ascending) */
    /* robust modifications: dead zone d0, leakage sigma toward th0, gain margin gm (cap 2 gm) */
    double d0, sigma, th0[5], gm, g_cap;
    double xr, vr, ar, fr;
    double wc, g_fr;                  /* ground-velocity corner, friction gain */
    /* clipped-optimal and Lyapunov: fused Kalman/LQR matrix for the step G_dt (rows 1 + 2n, cols 3n + 2 nd) */
    double *G;                        /* NULL unless clipped-optimal or Lyapunov */
    double G_dt;                      /* step it was computed for; 0 = none */
    double *xhat;                     /* 2n, part of the state */
    double *wvec;                     /* work: 3n + 2 nd */
    double *ovec;                     /* work: 1 + 2n (the product, with gemv) */
    mrc_dgemv64_fn gemv;              /* NULL after mrc_law_init: plain loops */
    mrc_state st;
} mrc_law;

/* Check the configuration (every rule of ControllerConfig.__post_init__ that a single
 * parameter's declared range cannot say) and build the law. Returns 0, or nonzero with a
 * message "<name> = <value>: must be <rule>" in msg. The law owns heap memory: mrc_law_free. */
int mrc_law_init(mrc_law *law, const mrc_config *cfg, char *msg, size_t msg_len);
void mrc_law_free(mrc_law *law);
/* Back to the state after mrc_law_init (fmi2Reset keeps nothing; used by tests). */
void mrc_law_reset_state(mrc_law *law);

/* validate_step_size: 0 if dt is admissible, else nonzero with the reason in msg. */
int mrc_law_check_step(const mrc_law *law, double dt_s, char *msg, size_t msg_len);

/* One sample (MRControllerLaw.step): returns 0, or nonzero with a message (the step size was
 * rejected, or the Kalman design at a new step size failed) and the state unchanged.
 * x, v: every floor's displacement and velocity relative to the ground; accel: the absolute
 * floor accelerations; other: the force of the damper in story i when it is another
 * controller's (0 otherwise); n_stories values each. Inputs must be finite (the FMU checks). */
int mrc_law_step(mrc_law *law, const double *x, const double *v, double xg, double f,
                 const double *accel, const double *other, double dt_s, char *msg, size_t msg_len);

/* Physical damper estimates (sa, s0, a0, s2, sb) of the current theta_M. */
void mrc_law_damper_estimates(const mrc_law *law, double out[5]);

/* Number of doubles of the serialised law state and the copy in/out (for FMU states). */
size_t mrc_law_state_size(const mrc_law *law);
void mrc_law_state_save(const mrc_law *law, double *out);
void mrc_law_state_load(mrc_law *law, const double *in);

/* Shortest decimal text that reads back as x, as Python's repr(float) writes it ("1.0",
 * "1e-05", "inf", "nan"), so that messages match the Python build's word for word. */
void mrc_repr(double x, char *buf, size_t len);

#endif
