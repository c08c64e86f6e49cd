/* The compiled closed loop of the master; see mrc_loop.h. Each function names the Python code
 * it ports. Expressions keep the Python evaluation order on purpose (compiled with
 * -ffp-contract=off: no fused multiply-add), so that every double is rounded as in the direct
 * backend. */
#include "mrc_loop.h"
#include "mrc_damper.h"
#include "mrc_model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the controller's channels: 12 and its structure estimates (theta_S, MRC_N_THETA = 2N + 1) */
#define MRC_CONTROLLER_CHANNELS (12 + MRC_N_THETA)

/* SpencerBoucWenDamper: _RK4_H_LAMBDA, _RK4_MAX_SUBSTEPS (fmus/damper/mr_damper_models.py) */
#define BW_H_LAMBDA 1.5
#define BW_MAX_SUBSTEPS 20000

/* numpy.dot(A, x) of a C-ordered A (m x n): cblas_dgemv(row-major, no transpose). */
void mrc_matvec(mrc_dgemv64_fn gemv, long m, long n, const double *a, const double *x, double *y) {
    long i, j;
    if (gemv) {
        gemv(101, 111, (long long)m, (long long)n, 1.0, a, (long long)n, x, 1, 0.0, y, 1);
        return;
    }
    for (i = 0; i < m; i++) {
        double s = 0.0;
        const double *row = a + i * n;
        for (j = 0; j < n; j++) s += row[j] * x[j];
        y[i] = s;
    }
}

size_t mrc_run_size(void) { return sizeof(mrc_run); }

/* ---------------------------------------------------------------------------------------- */
/* the damper (LuGreDamper, SpencerBoucWenDamper)                                            */
/* ---------------------------------------------------------------------------------------- */
typedef struct {
    int model;
    const double *p;
    double vmax, zbound;
    int linear_hold;
    double z, y, u;          /* LuGre: z, 0, the clipped voltage; Bouc-Wen: z, y, u */
    double clip_count;
    double xd_prev, dt_prev; /* Bouc-Wen linear hold */
    double force;            /* the last force evaluated (0 before the first) */
} damper_t;

/* LuGreDamper.force_N / SpencerBoucWenDamper.force_N; with a non-finite input, or a force that
 * would not be finite, the previous force (DirectMRDamper._eval_force keeps it) */
static double damper_force(damper_t *d, double x, double xd, double v) {
    const double *p = d->p;
    double force;
    if (!(isfinite(x) && isfinite(xd) && isfinite(v))) return d->force;
    if (d->model == MRC_LOOP_LUGRE) {
        double z = d->z;
        if (!(0.0 <= v && v <= d->vmax)) v = v < 0.0 ? 0.0 : d->vmax;
        force = ((p[0] + p[1] * v) * z + p[2] * (xd - p[5] * fabs(xd) * z) + (p[3] + p[4] * v) * xd);
    } else {
        double u = d->u;
        double c0 = p[0] + p[1] * u;
        double c1 = p[3] + p[4] * u;
        double yd = ((p[7] + p[8] * u) * d->z + c0 * xd + p[2] * (x - d->y)) / (c0 + c1);
        force = c1 * yd + p[5] * x;
    }
    if (isfinite(force)) d->force = force;
    return d->force;
}

/* LuGreDamper.step (inputs finite, h > 0) */
static void lugre_step(damper_t *d, double xd, double v, double h) {
    const double *p = d->p;
    if (!(0.0 <= v && v <= d->vmax)) {
        v = v < 0.0 ? 0.0 : d->vmax;
        d->clip_count += 1.0;
    }
    d->u = v;
    d->z = mrc_lugre_z_step(d->z, xd, p[5], h);
}

/* SpencerBoucWenDamper.step: 0, or MRC_ERR_TOO_FAST with *nsub_out the sub-steps needed.
 * nsub_given > 0: that many RK4 sub-steps instead of the rule's (mrc_damper_series, for smooth
 * finite differences); *nsub_used (if not NULL): the sub-steps taken */
static int bw_step(damper_t *d, double x0, double xd, double v, double h, double *nsub_out,
                   long nsub_given, long *nsub_used) {
    const double *p = d->p;
    const double c0a = p[0], c0b = p[1], k0 = p[2], c1a = p[3], c1b = p[4];
    const double aa = p[7], ab = p[8], gam = p[9], beta = p[10], A = p[11], nexp = p[12],
                 eta = p[13];
    const double csa = c0a + c1a, csb = c0b + c1b;
    const int n_is_2 = nexp == 2.0;
    const double nm1 = nexp - 1.0;
    int clipped = 0;
    double sl, y, z, u0, uh, cs, al, yd, dd0, axd, axe, az, az_hi, lam, nsub_f;
    double hs, hs2, hs6, dvm, dxm, eh, du, xa, va;
    long nsub, k;
    if (!(0.0 <= v && v <= d->vmax)) {
        v = v < 0.0 ? 0.0 : d->vmax;
        clipped = 1;
    }
    if (d->linear_hold && d->dt_prev > 0.0) sl = (xd - d->xd_prev) / d->dt_prev;
    else sl = 0.0;
    y = d->y;
    z = d->z;
    u0 = d->u;
    /* local stiffness estimate -> number of RK4 sub-steps */
    uh = u0 > v ? u0 : v;
    cs = csa + csb * uh;
    al = aa + ab * uh;
    yd = (al * z + (c0a + c0b * u0) * xd + k0 * (x0 - y)) / (csa + csb * u0);
    dd0 = fabs(xd - yd);
    axd = fabs(xd);
    axe = fabs(xd + sl * h);
    if (axe > axd) axd = axe;
    if (axd > dd0) dd0 = axd;
    az = fabs(z);
    az_hi = az + A * dd0 * h;
    if (az_hi > d->zbound) az_hi = az > d->zbound ? az : d->zbound;
    if (n_is_2) lam = (A * al + k0) / cs + 2.0 * (gam + fabs(beta)) * az_hi * dd0;
    else lam = (A * al + k0) / cs + nexp * (gam + fabs(beta)) * pow(az_hi, nexp - 1.0) * dd0;
    if (nsub_given > 0) {
        nsub = nsub_given;
    } else {
        nsub_f = h * lam * (1.0 / BW_H_LAMBDA);
        if (!(nsub_f < (double)BW_MAX_SUBSTEPS)) {  /* also NaN and inf */
            *nsub_out = isfinite(nsub_f) ? floor(nsub_f) + 1.0 : nsub_f;
            return MRC_ERR_TOO_FAST;
        }
        nsub = (long)nsub_f + 1;
        if (nsub > BW_MAX_SUBSTEPS) {
            *nsub_out = (double)nsub;
            return MRC_ERR_TOO_FAST;
        }
    }
    if (nsub_used) *nsub_used = nsub;
    /* RK4 on (y, z) with the exact u(tau) and the held x(tau), x'(tau) at stage times */
    hs = h / (double)nsub;
    hs2 = 0.5 * hs;
    hs6 = hs / 6.0;
    dvm = sl * hs2;
    dxm = hs2 * 0.5 * dvm;
    eh = exp(-eta * hs2);
    du = u0 - v;
    xa = x0;
    va = xd;
    for (k = 0; k < nsub; k++) {
        double dm = du * eh, de = dm * eh;
        double vm = va + dvm, ve = vm + dvm;
        double xm = xa + hs2 * va + dxm, xe = xa + hs * va + 4.0 * dxm;
        double u, al1, c01, ic1, alm, c0m, icm, ale, c0e, ice;
        double ky1, ky2, ky3, ky4, kz1, kz2, kz3, kz4, z2, z3, z4, dd, q;
        u = v + du;
        al1 = aa + ab * u; c01 = c0a + c0b * u; ic1 = 1.0 / (csa + csb * u);
        u = v + dm;
        alm = aa + ab * u; c0m = c0a + c0b * u; icm = 1.0 / (csa + csb * u);
        u = v + de;
        ale = aa + ab * u; c0e = c0a + c0b * u; ice = 1.0 / (csa + csb * u);
        if (n_is_2) {
            ky1 = (al1 * z + c01 * va + k0 * (xa - y)) * ic1;
            dd = va - ky1;
            kz1 = dd * (A - beta * z * z) - gam * fabs(dd) * z * fabs(z);
            z2 = z + hs2 * kz1;
            ky2 = (alm * z2 + c0m * vm + k0 * (xm - y - hs2 * ky1)) * icm;
            dd = vm - ky2;
            kz2 = dd * (A - beta * z2 * z2) - gam * fabs(dd) * z2 * fabs(z2);
            z3 = z + hs2 * kz2;
            ky3 = (alm * z3 + c0m * vm + k0 * (xm - y - hs2 * ky2)) * icm;
            dd = vm - ky3;
            kz3 = dd * (A - beta * z3 * z3) - gam * fabs(dd) * z3 * fabs(z3);
            z4 = z + hs * kz3;
            ky4 = (ale * z4 + c0e * ve + k0 * (xe - y - hs * ky3)) * ice;
            dd = ve - ky4;
            kz4 = dd * (A - beta * z4 * z4) - gam * fabs(dd) * z4 * fabs(z4);
        } else {
            ky1 = (al1 * z + c01 * va + k0 * (xa - y)) * ic1;
            dd = va - ky1;
            q = pow(fabs(z), nm1);
            kz1 = dd * (A - beta * fabs(z) * q) - gam * fabs(dd) * z * q;
            z2 = z + hs2 * kz1;
            ky2 = (alm * z2 + c0m * vm + k0 * (xm - y - hs2 * ky1)) * icm;
            dd = vm - ky2;
            q = pow(fabs(z2), nm1);
            kz2 = dd * (A - beta * fabs(z2) * q) - gam * fabs(dd) * z2 * q;
            z3 = z + hs2 * kz2;
            ky3 = (alm * z3 + c0m * vm + k0 * (xm - y - hs2 * ky2)) * icm;
            dd = vm - ky3;
            q = pow(fabs(z3), nm1);
            kz3 = dd * (A - beta * fabs(z3) * q) - gam * fabs(dd) * z3 * q;
            z4 = z + hs * kz3;
            ky4 = (ale * z4 + c0e * ve + k0 * (xe - y - hs * ky3)) * ice;
            dd = ve - ky4;
            q = pow(fabs(z4), nm1);
            kz4 = dd * (A - beta * fabs(z4) * q) - gam * fabs(dd) * z4 * q;
        }
        y += hs6 * (ky1 + 2.0 * (ky2 + ky3) + ky4);
        z += hs6 * (kz1 + 2.0 * (kz2 + kz3) + kz4);
        xa = xe;
        va = ve;
        du = de;
    }
    d->y = y;
    d->z = z;
    d->u = v + (u0 - v) * exp(-eta * h);
    d->xd_prev = xd;
    d->dt_prev = h;
    if (clipped) d->clip_count += 1.0;
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
/* the run                                                                                   */
/* ---------------------------------------------------------------------------------------- */
typedef struct {
    damper_t d;
    mrc_law law;
    int law_ready;
    double x, xd, v;          /* the damper's inputs (held over the step) */
    double force;             /* its force output */
    double ctl_in[MRC_N_INPUTS]; /* the controller's inputs, value-reference order */
    double ctl_out[MRC_CONTROLLER_CHANNELS];
} device_t;

typedef struct {
    mrc_run *r;
    int n, n2, nz, ny;
    double *s, *z, *tmp, *yv;     /* ShearFrame: z = [x; x'; xg''; f_1..f_n], s = z[:2n] */
    device_t *dev;
    double *fin;                  /* the structure's force input of each device (its story) */
    const double *abd_p[MRC_N_STORIES], *a_p[MRC_N_STORIES]; /* the column prefixes, m = 1..n */
    double *row;                  /* every channel's value at the recorded point */
    int n_channels;
} loop_t;

static int fail_at(mrc_run *r, int unit, int device, int kind, int index, double t, double value) {
    r->err_unit = unit;
    r->err_device = device;
    r->err_kind = kind;
    r->err_index = index;
    r->err_time = t;
    r->err_value = value;
    return 1;
}

/* the structure's force input of story column c: its device's force, else the fixed value */
static void set_forces(loop_t *L) {
    int d;
    for (d = 0; d < L->r->n_dev; d++) {
        const double f = L->fin[d];
        if (isfinite(f)) L->z[L->n2 + 1 + L->r->dev[d].force_column] = f;
    }
}

/* ShearFrame._set_forces: m, the highest story whose force is nonzero (at least 1); the
 * products use the columns of [x; x'; xg''; f_1..f_m] only (ShearFrame's column prefixes) */
static int force_prefix(const loop_t *L) {
    int m;
    for (m = L->n; m > 1; m--)
        if (L->z[L->n2 + m] != 0.0) break;
    return m;
}

/* DirectShearFrame._refresh (ShearFrame._outputs_at) with the current force inputs (a non-finite
 * force is not applied: what the direct adapter keeps from its previous refresh at this state):
 * y = [x; x'; A_acc z; drifts; drift velocities] */
static void structure_outputs(loop_t *L) {
    const int n = L->n, n2 = L->n2;
    const double *s = L->s;
    double *y = L->yv;
    int m, i;
    set_forces(L);
    m = force_prefix(L);
    for (i = 0; i < n2; i++) y[i] = s[i];
    mrc_matvec(L->r->gemv, n, n2 + 1 + m, L->a_p[m - 1], L->z, y + n2);
    y[3 * n] = s[0];
    for (i = 1; i < n; i++) y[3 * n + i] = s[i] - s[i - 1];
    y[4 * n] = s[n];
    for (i = 1; i < n; i++) y[4 * n + i] = s[n + i] - s[n + i - 1];
}

/* an output of the structure without feedthrough (x, x', drift, drift velocity), from the
 * state: what its row of Y gives (rows of +-1 and 0 entries: the same double) */
static double state_output(const loop_t *L, int row) {
    const int n = L->n;
    if (row < 2 * n) return L->s[row];
    if (row >= 3 * n && row < 4 * n) {
        const int i = row - 3 * n;
        return i == 0 ? L->s[0] : L->s[i] - L->s[i - 1];
    }
    if (row >= 4 * n && row < 5 * n) {
        const int i = row - 4 * n;
        return i == 0 ? L->s[n] : L->s[n + i] - L->s[n + i - 1];
    }
    return L->yv[row];
}

static double source_value(const loop_t *L, const mrc_source *src, double xg, int from_state) {
    switch (src->kind) {
    case MRC_SRC_GROUND: return xg;
    case MRC_SRC_OUTPUT: return from_state ? state_output(L, src->index) : L->yv[src->index];
    case MRC_SRC_FORCE: return L->dev[src->index].force;
    case MRC_SRC_VOLTAGE: return L->dev[src->index].ctl_out[0];
    default: return src->value;
    }
}

/* DirectShearFrame's step (ShearFrame.step): finite inputs, then s+ = [Ad | Bd] z, refused
 * (MRC_ERR_STATE, err_index: the first non-finite value in the outputs, err_value: it) when
 * the new state or the outputs at it are not finite */
static int structure_step(loop_t *L, double t, double xg) {
    int i, d;
    if (!isfinite(xg)) return fail_at(L->r, MRC_UNIT_STRUCTURE, 0, MRC_ERR_INPUT, 0, t, xg);
    for (d = 0; d < L->r->n_dev; d++)
        if (!isfinite(L->fin[d]))
            return fail_at(L->r, MRC_UNIT_STRUCTURE, 0, MRC_ERR_INPUT, 1 + L->r->dev[d].force_column, t,
                           L->fin[d]);
    L->z[L->n2] = xg;
    set_forces(L);
    {
        const int m = force_prefix(L);
        mrc_matvec(L->r->gemv, L->n2, L->n2 + 1 + m, L->abd_p[m - 1], L->z, L->tmp);
    }
    for (i = 0; i < L->n2; i++)
        if (!isfinite(L->tmp[i])) return fail_at(L->r, MRC_UNIT_STRUCTURE, 0, MRC_ERR_STATE, i, t, L->tmp[i]);
    for (i = 0; i < L->n2; i++) L->s[i] = L->tmp[i];
    structure_outputs(L);
    for (i = 0; i < L->ny; i++)
        if (!isfinite(L->yv[i])) return fail_at(L->r, MRC_UNIT_STRUCTURE, 0, MRC_ERR_STATE, i, t, L->yv[i]);
    return 0;
}

/* DirectMRDamper's step, on the inputs held in the device */
static int damper_step(loop_t *L, int k, double t) {
    device_t *D = &L->dev[k];
    damper_t *d = &D->d;
    double nsub = 0.0;
    if (!isfinite(D->x)) return fail_at(L->r, MRC_UNIT_DAMPER, k, MRC_ERR_INPUT, 0, t, D->x);
    if (!isfinite(D->xd)) return fail_at(L->r, MRC_UNIT_DAMPER, k, MRC_ERR_INPUT, 1, t, D->xd);
    if (!isfinite(D->v)) return fail_at(L->r, MRC_UNIT_DAMPER, k, MRC_ERR_INPUT, 2, t, D->v);
    if (d->model == MRC_LOOP_LUGRE) {
        lugre_step(d, D->xd, D->v, L->r->h);
    } else if (bw_step(d, D->x, D->xd, D->v, L->r->h, &nsub, 0, NULL)) {
        L->r->err_value2 = nsub;
        return fail_at(L->r, MRC_UNIT_DAMPER, k, MRC_ERR_TOO_FAST, 1, t, D->xd);
    }
    if (!(isfinite(d->z) && isfinite(d->y))) {
        L->r->err_value2 = D->xd;
        return fail_at(L->r, MRC_UNIT_DAMPER, k, MRC_ERR_STATE, 0, t, D->x);
    }
    return 0;
}

/* MRController.fmu's inputs (value-reference order, mr_controller_fmu.input_names; the
 * positions of mrc_model.h) -> the law's step */
static int law_step(mrc_law *law, const double *in, double h, char *msg, size_t len) {
    double x[MRC_N_STORIES], xd[MRC_N_STORIES], acc[MRC_N_STORIES], other[MRC_N_STORIES];
    int j;
    for (j = 0; j < MRC_N_STORIES; j++) {
        x[j] = in[MRC_IN_DISPLACEMENT[j]];
        xd[j] = in[MRC_IN_VELOCITY[j]];
        acc[j] = in[MRC_IN_ABSOLUTE_ACCELERATION[j]];
        other[j] = in[MRC_IN_OTHER_DAMPER_FORCE[j]];
    }
    return mrc_law_step(law, x, xd, in[MRC_IN_GROUND_ACCELERATION], in[MRC_IN_DAMPER_FORCE], acc, other, h,
                        msg, len);
}

/* DirectMRController's step on its inputs (value-reference order) */
static int controller_step(loop_t *L, int k, double t) {
    device_t *D = &L->dev[k];
    const double *in = D->ctl_in;
    int j;
    mrc_state *st;
    for (j = 0; j < L->r->n_ctl_inputs; j++)
        if (!isfinite(in[j])) return fail_at(L->r, MRC_UNIT_CONTROLLER, k, MRC_ERR_INPUT, j, t, in[j]);
    if (law_step(&D->law, in, L->r->h, L->r->err_msg, sizeof L->r->err_msg))
        return fail_at(L->r, MRC_UNIT_CONTROLLER, k, MRC_ERR_STEP, 0, t, 0.0);
    st = &D->law.st;
    if (!isfinite(st->voltage_V))
        return fail_at(L->r, MRC_UNIT_CONTROLLER, k, MRC_ERR_OUTPUT, 0, t, st->voltage_V);
    D->ctl_out[0] = st->voltage_V;
    D->ctl_out[1] = st->command_force_N;
    D->ctl_out[2] = st->estimated_force_N;
    D->ctl_out[3] = st->identification_error_N;
    D->ctl_out[4] = st->z_hat_m;
    mrc_law_damper_estimates(&D->law, D->ctl_out + 5);
    for (j = 0; j < MRC_N_THETA; j++) D->ctl_out[10 + j] = st->ths[j];
    D->ctl_out[10 + MRC_N_THETA] = st->xi_m_per_s;
    D->ctl_out[11 + MRC_N_THETA] = (double)st->saturation_count;
    return 0;
}

/* a controller's inputs from their sources (the structure's outputs yv, the ground, the
 * dampers' forces) */
static void controller_inputs(loop_t *L, int k, double xg) {
    const mrc_source *src = L->r->dev[k].ctl_in;
    double *in = L->dev[k].ctl_in;
    int j;
    for (j = 0; j < L->r->n_ctl_inputs; j++) in[j] = source_value(L, &src[j], xg, 0);
}

/* Gauss-Seidel: a damper's inputs (the structure's state outputs, its voltage source), its
 * force, and the force into the structure */
static void damper_read(loop_t *L, int k, double xg) {
    device_t *D = &L->dev[k];
    const mrc_device *spec = &L->r->dev[k];
    D->x = source_value(L, &spec->displacement, xg, 1);
    D->xd = source_value(L, &spec->velocity, xg, 1);
    D->v = source_value(L, &spec->voltage, xg, 1);
    D->force = damper_force(&D->d, D->x, D->xd, D->v);
    L->fin[k] = D->force;
}

/* hand the buffered rows to the flush callback (recording in chunks) */
static int flush_rows(mrc_run *r) {
    long rows = r->buffered;
    r->buffered = 0;
    if (rows > 0 && r->flush && r->flush(rows)) {
        r->err_kind = MRC_ERR_FLUSH;
        return 1;
    }
    return 0;
}

/* one recorded row: channel values -> the run's output; nonzero if a flush asked to stop */
static int record(loop_t *L, double xg) {
    mrc_run *r = L->r;
    double *row = L->row, *o = r->out + (size_t)r->buffered * (size_t)r->n_rec;
    int j, k;
    row[0] = xg;
    for (j = 0; j < L->ny; j++) row[1 + j] = L->yv[j];
    for (k = 0; k < r->n_dev; k++) {
        const device_t *D = &L->dev[k];
        double *b = row + 1 + L->ny + k * (MRC_DAMPER_CHANNELS + MRC_CONTROLLER_CHANNELS);
        b[0] = D->force;
        b[1] = D->d.z;
        b[2] = D->d.model == MRC_LOOP_LUGRE ? 0.0 : D->d.y;
        b[3] = D->d.u;
        b[4] = D->d.clip_count;
        if (r->with_controller)
            for (j = 0; j < MRC_CONTROLLER_CHANNELS; j++) b[MRC_DAMPER_CHANNELS + j] = D->ctl_out[j];
    }
    for (j = 0; j < r->n_rec; j++) o[j] = row[r->rec[j]];
    r->rows++;
    r->buffered++;
    return (r->chunk_rows > 0 && r->buffered >= r->chunk_rows) ? flush_rows(r) : 0;
}

static int build_controller(loop_t *L, int k) {
    mrc_config cfg;
    mrc_run *r = L->r;
    const mrc_device *spec = &r->dev[k];
    device_t *D = &L->dev[k];
    memset(&cfg, 0, sizeof cfg);
    mrc_fill_config(spec->ctl_real, spec->ctl_int, &cfg);
    if (mrc_law_init(&D->law, &cfg, r->err_msg, sizeof r->err_msg))
        return fail_at(r, MRC_UNIT_CONTROLLER, k, MRC_ERR_INIT, 0, 0.0, 0.0);
    D->law_ready = 1;
    D->law.gemv = r->gemv;
    if (D->law.G && spec->ctl_G) {  /* the Python build's gain for this step (scipy's design) */
        const long ng = (long)(1 + 2 * L->n) * (long)(3 * L->n + 2 * D->law.nd);
        if (spec->ctl_G_size != ng) {
            snprintf(r->err_msg, sizeof r->err_msg, "mrc_run: the clipped-optimal gain has %ld entries, the law "
                     "%ld", spec->ctl_G_size, ng);
            return fail_at(r, MRC_UNIT_CONTROLLER, k, MRC_ERR_INIT, 0, 0.0, 0.0);
        }
        memcpy(D->law.G, spec->ctl_G, sizeof(double) * (size_t)ng);
        D->law.G_dt = r->h;
    }
    memcpy(D->ctl_out, spec->ctl_start, sizeof D->ctl_out);
    return 0;
}

/* cosim/master/algorithms.py, GaussSeidel */
static int run_gauss_seidel(loop_t *L) {
    mrc_run *r = L->r;
    const double h = r->h;
    const int nd = r->n_dev;
    long k, next_rec = 0;
    int d;
    for (k = 0; k <= r->n_steps; k++) {
        const double t = (double)k * h, xg = r->ground[k];
        for (d = 0; d < nd; d++) damper_read(L, d, xg);
        if (r->with_controller) {
            structure_outputs(L);
            for (d = 0; d < nd; d++) controller_inputs(L, d, xg);
            for (d = 0; d < nd; d++)
                if (controller_step(L, d, t)) return 1;
            for (d = 0; d < nd; d++) damper_read(L, d, xg);
        }
        if (k == next_rec) {
            structure_outputs(L);
            if (record(L, xg)) return 1;
            next_rec += r->decimation;
        }
        if (k == r->n_steps) break;
        if (structure_step(L, t, xg)) return 1;
        for (d = 0; d < nd; d++)
            if (damper_step(L, d, t)) return 1;
    }
    return 0;
}

/* cosim/master/algorithms.py, Jacobi: every unit steps on the inputs written at the end of
 * the previous step; then every output is read, the row recorded, and every input written */
static void jacobi_read(loop_t *L) {
    int d;
    structure_outputs(L);  /* with the force inputs it holds */
    for (d = 0; d < L->r->n_dev; d++) {
        device_t *D = &L->dev[d];
        D->force = damper_force(&D->d, D->x, D->xd, D->v);
    }
}

static void jacobi_write(loop_t *L, double g) {
    mrc_run *r = L->r;
    int d;
    for (d = 0; d < r->n_dev; d++) {
        device_t *D = &L->dev[d];
        L->fin[d] = D->force;
        D->x = source_value(L, &r->dev[d].displacement, g, 0);
        D->xd = source_value(L, &r->dev[d].velocity, g, 0);
        if (r->dev[d].voltage.kind == MRC_SRC_VOLTAGE) D->v = L->dev[r->dev[d].voltage.index].ctl_out[0];
    }
    if (r->with_controller)
        for (d = 0; d < r->n_dev; d++) controller_inputs(L, d, g);
}

static int run_jacobi(loop_t *L) {
    mrc_run *r = L->r;
    const double h = r->h;
    const int nd = r->n_dev;
    int units = 1 + nd * (1 + r->with_controller), it, d;
    long k, next_rec;
    double s_xg = 0.0, g;
    g = r->ground[0];
    for (it = 0; it < units; it++) {
        jacobi_read(L);
        if (it == units - 1 && record(L, g)) return 1;
        jacobi_write(L, g);
        s_xg = g;
    }
    next_rec = r->decimation;
    for (k = 0; k < r->n_steps; k++) {
        const double t = (double)k * h;
        if (structure_step(L, t, s_xg)) return 1;
        for (d = 0; d < nd; d++)
            if (damper_step(L, d, t)) return 1;
        if (r->with_controller)
            for (d = 0; d < nd; d++)
                if (controller_step(L, d, t)) return 1;
        g = r->ground[k + 1];
        jacobi_read(L);
        if (k + 1 == next_rec) {
            if (record(L, g)) return 1;
            next_rec += r->decimation;
        }
        jacobi_write(L, g);
        s_xg = g;
    }
    return 0;
}

int mrc_run_one(mrc_run *r) {
    loop_t L;
    int rc, n = r->n, d;
    r->rows = 0;
    r->buffered = 0;
    r->err_unit = MRC_UNIT_NONE;
    r->err_device = 0;
    r->err_kind = MRC_ERR_NONE;
    r->err_index = 0;
    r->err_time = r->err_value = r->err_value2 = 0.0;
    r->err_msg[0] = '\0';
    if (n != MRC_N_STORIES || r->decimation < 1 || r->n_steps < 0 || !(r->h > 0.0) || r->n_dev < 0
        || r->n_dev > MRC_N_STORIES || (r->with_controller && r->n_ctl_inputs > MRC_N_INPUTS)) {
        snprintf(r->err_msg, sizeof r->err_msg, "mrc_run: n = %d (library built for %d), "
                 "decimation = %ld, n_steps = %ld, %d dampers: not a valid run", n, MRC_N_STORIES,
                 r->decimation, r->n_steps, r->n_dev);
        r->err_kind = MRC_ERR_INIT;
        return 1;
    }
    memset(&L, 0, sizeof L);
    L.r = r;
    L.n = n;
    L.n2 = 2 * n;
    L.nz = 3 * n + 1;
    L.ny = 5 * n;
    L.n_channels = 1 + L.ny + r->n_dev * (MRC_DAMPER_CHANNELS + MRC_CONTROLLER_CHANNELS);
    L.z = (double *)calloc((size_t)L.nz, sizeof(double));
    L.tmp = (double *)calloc((size_t)L.n2, sizeof(double));
    L.yv = (double *)calloc((size_t)L.ny, sizeof(double));
    L.row = (double *)calloc((size_t)L.n_channels, sizeof(double));
    L.dev = (device_t *)calloc((size_t)(r->n_dev > 0 ? r->n_dev : 1), sizeof(device_t));
    L.fin = (double *)calloc((size_t)(r->n_dev > 0 ? r->n_dev : 1), sizeof(double));
    if (!L.z || !L.tmp || !L.yv || !L.row || !L.dev || !L.fin) {
        free(L.z); free(L.tmp); free(L.yv); free(L.row); free(L.dev); free(L.fin);
        snprintf(r->err_msg, sizeof r->err_msg, "mrc_run: out of memory");
        r->err_kind = MRC_ERR_INIT;
        return 1;
    }
    L.s = L.z;
    for (d = 0; d < n; d++) L.z[L.n2 + 1 + d] = r->fixed_force[d];
    {
        size_t off_a = 0, off_y = 0;
        for (d = 0; d < n; d++) {  /* the prefixes of m = d + 1 columns of forces, one after another */
            L.abd_p[d] = r->abd + off_a;
            L.a_p[d] = r->amat + off_y;
            off_a += (size_t)L.n2 * (size_t)(L.n2 + 2 + d);
            off_y += (size_t)L.n * (size_t)(L.n2 + 2 + d);
        }
    }
    rc = 0;
    for (d = 0; d < r->n_dev && !rc; d++) {
        device_t *D = &L.dev[d];
        const mrc_device *spec = &r->dev[d];
        memset(&D->d, 0, sizeof D->d);
        D->d.model = spec->damper_model;
        D->d.p = spec->damper_p;
        D->d.vmax = spec->damper_vmax;
        D->d.zbound = spec->bw_zbound;
        D->d.linear_hold = spec->bw_linear_hold;
        D->v = spec->voltage.kind == MRC_SRC_CONST ? spec->voltage.value : 0.0;
        D->ctl_out[0] = 0.0;
        if (r->with_controller) rc = build_controller(&L, d);
    }
    if (!rc) rc = r->jacobi ? run_jacobi(&L) : run_gauss_seidel(&L);
    if (!rc && r->chunk_rows > 0) rc = flush_rows(r);
    for (d = 0; d < r->n_dev; d++)
        if (L.dev[d].law_ready) mrc_law_free(&L.dev[d].law);
    free(L.z); free(L.tmp); free(L.yv); free(L.row); free(L.dev); free(L.fin);
    return rc;
}

long mrc_run_batch(mrc_run *runs, long count) {
    long i, failed = 0;
    for (i = 0; i < count; i++)
        if (mrc_run_one(&runs[i])) failed++;
    return failed;
}

/* ---------------------------------------------------------------------------------------- */
/* one damper over a sampled record (cosim/identification)                                   */
/* ---------------------------------------------------------------------------------------- */
long mrc_damper_series(int model, const double *p, double vmax, double zbound, int linear_hold, long n,
                       const double *dt, const double *x, const double *xd, const double *v, double *f,
                       long *nsub, int nsub_mode, int *err_kind) {
    damper_t d;
    long k;
    double needed = 0.0;
    memset(&d, 0, sizeof d);
    d.model = model;
    d.p = p;
    d.vmax = vmax;
    d.zbound = zbound;
    d.linear_hold = linear_hold;
    *err_kind = MRC_ERR_NONE;
    for (k = 0; k < n; k++) {
        if (!(isfinite(x[k]) && isfinite(xd[k]) && isfinite(v[k]))) {
            *err_kind = MRC_ERR_INPUT;
            return k + 1;
        }
        f[k] = damper_force(&d, x[k], xd[k], v[k]);
        if (k == n - 1) break;
        if (!(dt[k] > 0.0)) {
            *err_kind = MRC_ERR_STEP;
            return k + 1;
        }
        if (model == MRC_LOOP_LUGRE) {
            lugre_step(&d, xd[k], v[k], dt[k]);
        } else {
            long given = (nsub && nsub_mode == 1) ? nsub[k] : 0;
            long *used = (nsub && nsub_mode == 0) ? nsub + k : NULL;
            if (bw_step(&d, x[k], xd[k], v[k], dt[k], &needed, given, used)) {
                *err_kind = MRC_ERR_TOO_FAST;
                return k + 1;
            }
        }
        if (!(isfinite(d.z) && isfinite(d.y) && isfinite(d.u))) {
            *err_kind = MRC_ERR_STATE;
            return k + 1;
        }
    }
    return 0;
}
