/* The modified LuGre damper's exact internal-state update (fmus/damper/mr_damper_models.py,
 * lugre_z_step), the one C definition of it: the native controller's balanced coordinate scale
 * (mrc_law.c) and the compiled closed loop's LuGre damper (cosim/csrc/mrc_loop.c) both use it,
 * so the two C builds cannot drift apart. With the stroke velocity x' held over dt:
 *
 *     z(t + dt) = z + (zs - z) (1 - e^(-a0 |x'| dt)),   zs = sign(x') / a0
 *
 * (z unchanged for x' = 0), written as the Python code writes it (-expm1 for 1 - e^-y), so
 * that the results are the Python build's bit for bit (compiled with -ffp-contract=off). */
#ifndef MRC_DAMPER_H
#define MRC_DAMPER_H

#include <math.h>

static inline double mrc_lugre_z_step(double z, double xd, double a0, double dt) {
    double zs;
    if (xd == 0.0) return z;
    zs = copysign(1.0 / a0, xd);
    return z + (zs - z) * -expm1(-a0 * fabs(xd) * dt);
}

#endif
