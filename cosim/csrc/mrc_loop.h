/* The compiled closed loop of the master (backend "compiled", cosim/master/backends/compiled.py):
 * a linear building (ShearFrame) with any number of dampers (MRDamper), each with its controller
 * (MRController), and the ground motion, stepped in one C loop.
 *
 * The structure, the damper and the coupling are C ports of the Python physics
 * (fmus/structure/shear_frame_models.py, fmus/damper/mr_damper_models.py) and of the master's
 * two orders (cosim/master/algorithms.py), written to repeat the Python arithmetic operation for operation;
 * the controller is the C99 law of MRControllerNative.fmu (fmus/controller_native/src/mrc_law.c).
 * What Python computes once per run (the discrete structure matrices from scipy's expm, the
 * clipped-optimal gain from scipy's Riccati solvers, the ground samples, every parameter check)
 * is passed in; nothing here allocates per step or keeps global state, so runs may go on in
 * several threads at once.
 */
#ifndef MRC_LOOP_H
#define MRC_LOOP_H

#include "mrc_law.h"

/* Damper models (MRDamper.fmu parameter "model"). */
#define MRC_LOOP_LUGRE 1
#define MRC_LOOP_BOUC_WEN 2

/* Units (err_unit). */
#define MRC_UNIT_NONE 0
#define MRC_UNIT_STRUCTURE 1
#define MRC_UNIT_DAMPER 2
#define MRC_UNIT_CONTROLLER 3

/* Errors (err_kind): what the direct backend would raise (cosim/master/backends/compiled.py
 * writes its text). */
#define MRC_ERR_NONE 0
#define MRC_ERR_INPUT 1         /* a non-finite input (err_index, err_value) */
#define MRC_ERR_STEP 2          /* the step failed; err_msg says why */
#define MRC_ERR_STATE 3         /* the damper's new state is not finite (err_value: the
                                   displacement, err_value2: the velocity); the structure's
                                   new state or outputs are not finite (err_index: the first
                                   such value in [x; x'; xa''; d], err_value: it) */
#define MRC_ERR_OUTPUT 4        /* the control law produced a non-finite value */
#define MRC_ERR_INIT 5          /* the controller could not be built; err_msg says why */
#define MRC_ERR_TOO_FAST 6      /* Bouc-Wen: more RK4 sub-steps than allowed (err_value: the
                                   velocity, err_value2: the sub-steps needed) */
#define MRC_ERR_FLUSH 7         /* the flush callback asked to stop (the caller knows why) */

/* Recorded channels: 0 ground acceleration; 1 + j the structure's output j (x, x', xa'', d, d',
 * N each); then per damper (in the order of dev): its force, z, y, filtered_voltage,
 * voltage_clip_count, and its controller's voltage, command_force, estimated_force,
 * identification_error, observer_state, damper_estimate (5), structure_estimate (2N + 1),
 * reference_error, sensor_saturation_count (MRC_CONTROLLER_CHANNELS, mrc_loop.c). */
#define MRC_DAMPER_CHANNELS 5

/* Where an input's value comes from (the connection that feeds it). */
#define MRC_SRC_CONST 0          /* value: a fixed input or its start value */
#define MRC_SRC_GROUND 1         /* the ground acceleration */
#define MRC_SRC_OUTPUT 2         /* the structure's output index (x, x', xa'', d, d': N each) */
#define MRC_SRC_FORCE 3          /* the force of damper index */
#define MRC_SRC_VOLTAGE 4        /* the voltage of the controller of damper index */

typedef struct {
    int kind;
    int index;
    double value;
} mrc_source;

/* One damper and its controller. */
typedef struct {
    int force_column;        /* its force is the structure's input damper_force[force_column + 1] */
    int damper_model;        /* MRC_LOOP_LUGRE or MRC_LOOP_BOUC_WEN */
    double damper_p[14];     /* LuGre: sa s0 s1 s2 sb a0; Bouc-Wen: c0a c0b k0 c1a c1b k1 x0
                                alpha_a alpha_b gamma beta A n eta (MRDamper.fmu order) */
    double damper_vmax;
    double bw_zbound;        /* Bouc-Wen (A / (gamma + beta))^(1/n), from Python */
    int bw_linear_hold;      /* 1: the linear velocity hold (the FMU's) */
    mrc_source displacement, velocity, voltage; /* the damper's inputs: a structure output
                                                   without feedthrough or a constant; a
                                                   controller's voltage or a constant */
    /* the controller (with_controller) */
    const double *ctl_real;  /* MRController.fmu parameter values, by value reference */
    const int *ctl_int;
    const double *ctl_G;     /* clipped-optimal gain for h, or NULL */
    long ctl_G_size;         /* its number of doubles */
    const double *ctl_start; /* start values of the controller channels */
    const mrc_source *ctl_in;/* the source of each controller input, value-reference order */
} mrc_device;

typedef struct {
    /* the system */
    int n;                   /* stories */
    int n_dev;               /* dampers (0: the structure alone) */
    int with_controller;     /* 0: the dampers at their fixed voltages */
    int jacobi;              /* 0: Gauss-Seidel, 1: Jacobi */
    long n_steps;
    double h;
    const double *abd;       /* [Ad | Bd] of z = [x; x'; xg''; f_1..f_n], row-major, as its n column
                                prefixes one after another: 2n x (2n + 1 + m) for m = 1..n (a
                                product uses the prefix of m = the highest story with a nonzero
                                force, at least 1: what ShearFrame does) */
    const double *amat;      /* the acceleration rows of the output map (n rows), its n column
                                prefixes the same way (the other outputs are the state and its
                                differences: ShearFrame._outputs_at) */
    const double *ground;    /* n_steps + 1 samples */
    const double *fixed_force; /* n: structure.damper_force[i] where no damper drives it */
    const mrc_device *dev;   /* n_dev dampers */
    int n_ctl_inputs;        /* inputs of each controller */
    mrc_dgemv64_fn gemv;     /* numpy's BLAS matrix-vector product, or NULL: plain loops */
    /* recording */
    long decimation;         /* >= 1 */
    int n_rec;
    const int *rec;          /* channel of each recorded column */
    double *out;             /* (n_steps / decimation + 1) x n_rec, row-major; or chunk_rows x n_rec */
    /* result */
    long rows;               /* rows written */
    int err_unit, err_device, err_kind, err_index;
    double err_time, err_value, err_value2;
    char err_msg[600];
    /* recording in chunks: with chunk_rows > 0, out holds chunk_rows rows, and flush(rows) is
     * called with the rows in out whenever it is full and at the end of the run (out is then
     * refilled from its first row); a nonzero return stops the run with MRC_ERR_FLUSH */
    long chunk_rows;         /* 0: out holds the whole run, flush is not called */
    int (*flush)(long rows);
    long buffered;           /* rows in out not yet handed to flush */
} mrc_run;

/* Run one closed loop; 0, or nonzero with the err_ fields set (rows holds the rows written). */
int mrc_run_one(mrc_run *run);
/* Run count closed loops one after another; the number that failed. */
long mrc_run_batch(mrc_run *runs, long count);
/* One damper (model, damper_p of mrc_run, v_max, bw_zbound, bw_linear_hold) over a sampled record of n
 * samples: at each sample k the force f[k] at the state of t_k for the inputs x[k], xd[k], v[k] (the
 * damper's force_N), then (k < n - 1) the damper's step over dt[k] with those inputs held: what MRDamper
 * does at a communication step of length dt[k]. nsub: NULL, or n - 1 Bouc-Wen sub-step counts, written
 * (nsub_mode 0: the rule's) or used instead of the rule (nsub_mode 1, each >= 1). Returns 0, or the
 * 1-based sample at which it stopped, with *err_kind MRC_ERR_INPUT (non-finite input), MRC_ERR_STEP
 * (dt <= 0), MRC_ERR_TOO_FAST or MRC_ERR_STATE (a non-finite state). */
long mrc_damper_series(int model, const double *p, double vmax, double zbound, int linear_hold, long n,
                       const double *dt, const double *x, const double *xd, const double *v, double *f,
                       long *nsub, int nsub_mode, int *err_kind);
/* sizeof(mrc_run), for the binding's layout check. */
size_t mrc_run_size(void);
/* y = A x through the run's product (gemv, or the plain loop with gemv NULL): for tests. */
void mrc_matvec(mrc_dgemv64_fn gemv, long m, long n, const double *a, const double *x, double *y);

#endif
