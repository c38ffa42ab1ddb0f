/* A control loop of a law exported by `timebound export`, closed on MuJoCo (plain C99 + libmujoco).
 *
 *   timebound export panda/rftsc --case full --out build/ctrl
 *   python -c "from timebound.plants.mujoco import packaged_mujoco_model as m; \
 *              open('build/panda.xml', 'w').write(m('panda', torque_limit=[float('inf')] * 7))"
 *   MJ=$(python -c "import mujoco, os; print(os.path.dirname(mujoco.__file__))")
 *   cc -std=c99 -O2 -ffp-contract=off -Ibuild/ctrl -I$MJ/include examples/mujoco/export_loop.c \
 *      build/ctrl/panda_rftsc_full.c $MJ/libmujoco.so.* -Wl,-rpath,$MJ -lm -o loop
 *   ./loop build/panda.xml 5000 0.1      # 5000 ticks, joint armature 0.1 kg m^2
 *
 * Each tick k (t = k Ts): y = the exported sensor of the plant state, ref = the exported
 * reference, u = the exported law's step, then the plant advances over the tick with u held
 * (through the exported actuator). The plant is MuJoCo: its acceleration is mj_forward's qacc at
 * (qpos, qvel) = x with ctrl = the applied torque. The state is advanced by the same fixed-step
 * classical RK4 as timebound's simulator (X + (c h) k per stage, ((k1 + 2 k2) + 2 k3) + k4, then
 * X + (h/6) acc; Ts/h steps per tick), so the loop equals `simulate` of the scenario with its
 * plant replaced by the `mujoco` plant (tests/test_mujoco_native.py checks 1e-12). With
 * --mj-step it calls MuJoCo's own mj_step (its RK4, model timestep h) instead: the same method
 * in MuJoCo's operation order, equal up to rounding.
 *
 * The model is set as timebound's MujocoPlant sets it: joint armature from the command line,
 * no damping or dry friction, no disturbance (the packaged Panda scenario's 2 sin(10 t) N m
 * window starts at 6 s: run less than 6 s), the payload body (mass 0 here) without MuJoCo's
 * "same frame" shortcut.
 *
 * Another export: -DTB_NAME=<name> -DTB_NAME_UPPER=<NAME> -DTB_HEADER='"<name>.h"'.
 * Output, one line each: "ticks N", "x i VALUE" (final state, %.17g), "u i VALUE" (last
 * command), "codes" (OR of the step return codes).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <mujoco/mujoco.h>

#ifndef TB_NAME
#define TB_NAME panda_rftsc_full
#define TB_NAME_UPPER PANDA_RFTSC_FULL
#define TB_HEADER "panda_rftsc_full.h"
#endif
#include TB_HEADER

#define TB_CAT_(a, b) a##b
#define TB_CAT(a, b) TB_CAT_(a, b)
#define FN(s) TB_CAT(TB_NAME, _##s)
#define SIZE(s) TB_CAT(TB_NAME_UPPER, _##s)
#define NX SIZE(NX)
#define NU SIZE(NU)
#define NV (NX / 2)

/* x' = (qvel, qacc) of mj_forward at x, with ctrl = u_applied */
static void derivative(const mjModel *m, mjData *d, const double *x, const double *u_applied, double *xdot)
{
    for (int i = 0; i < NV; i++) {
        d->qpos[i] = x[i];
        d->qvel[i] = x[NV + i];
        d->qfrc_applied[i] = 0.0;
    }
    for (int i = 0; i < NU; i++) d->ctrl[i] = u_applied[i];
    mj_forward(m, d);
    for (int i = 0; i < NV; i++) {
        xdot[i] = x[NV + i];
        xdot[NV + i] = d->qacc[i];
    }
}

/* one classical RK4 step of h, in the arithmetic order of timebound's rk4_step */
static void rk4(const mjModel *m, mjData *d, double t, double *x, double h, const double *u)
{
    static const double c[4] = {0.0, 0.5, 0.5, 1.0};
    double k[NX], xi[NX], acc[NX], ua[NU];
    for (int s = 0; s < 4; s++) {
        for (int j = 0; j < NX; j++) xi[j] = s == 0 ? x[j] : x[j] + (c[s] * h) * k[j];
        FN(actuator)(t + c[s] * h, u, ua);
        derivative(m, d, xi, ua, k);
        for (int j = 0; j < NX; j++) acc[j] = s == 0 ? k[j] : acc[j] + (s == 3 ? 1.0 : 2.0) * k[j];
    }
    for (int j = 0; j < NX; j++) x[j] = x[j] + (h / 6.0) * acc[j];
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: %s MODEL.xml N_TICKS [ARMATURE] [--mj-step]\n", argv[0]);
        return 2;
    }
    const long n_ticks = atol(argv[2]);
    const double armature = argc > 3 ? atof(argv[3]) : 0.0;
    const int use_mj_step = argc > 4 && strcmp(argv[4], "--mj-step") == 0;
    char error[1000] = "";
    mjModel *m = mj_loadXML(argv[1], NULL, error, sizeof(error));
    if (!m) {
        fprintf(stderr, "MuJoCo could not load %s: %s\n", argv[1], error);
        return 2;
    }
    if (m->nq != NV || m->nv != NV || m->nu != NU) {
        fprintf(stderr, "the model has nq=%ld nv=%ld nu=%ld; the export needs %d joints and %d motors\n", (long)m->nq, (long)m->nv, (long)m->nu, NV, NU);
        return 2;
    }
    for (int i = 0; i < NV; i++) {
        m->dof_armature[i] = armature;
        m->dof_damping[i] = 0.0;
        m->dof_frictionloss[i] = 0.0;
    }
    const int payload = mj_name2id(m, mjOBJ_BODY, "payload");
    if (payload >= 0) m->body_sameframe[payload] = mjSAMEFRAME_NONE;
    mjData *d = mj_makeData(m);

    const double Ts = SIZE(TS);
    const long n_sub = lround(Ts / m->opt.timestep) > 0 ? lround(Ts / m->opt.timestep) : 1;
    const double h = Ts / (double)n_sub;
    m->opt.timestep = h;
    m->opt.integrator = mjINT_RK4;

    double x[NX], y[SIZE(NY)], ref[SIZE(NREF)], u[NU], ua[NU];
    FN(state) state;
    FN(plant_initial_state)(x);
    FN(plant_output)(0.0, x, y);
    FN(reference)(0.0, ref);
    FN(init)(&state, y, ref);
    int codes = 0;
    for (long k = 0; k < n_ticks; k++) {
        const double t = (double)k * Ts;
        FN(plant_output)(t, x, y);
        FN(reference)(t, ref);
        codes |= FN(step)(&state, t, y, ref, u);
        if (use_mj_step) {
            FN(actuator)(t, u, ua);
            for (int i = 0; i < NV; i++) {
                d->qpos[i] = x[i];
                d->qvel[i] = x[NV + i];
                d->qfrc_applied[i] = 0.0;
            }
            for (int i = 0; i < NU; i++) d->ctrl[i] = ua[i];
            for (long s = 0; s < n_sub; s++) mj_step(m, d);
            for (int i = 0; i < NV; i++) {
                x[i] = d->qpos[i];
                x[NV + i] = d->qvel[i];
            }
        } else {
            for (long s = 0; s < n_sub; s++) rk4(m, d, t + (double)s * h, x, h, u);
        }
    }
    printf("ticks %ld\n", n_ticks);
    for (int i = 0; i < NX; i++) printf("x %d %.17g\n", i, x[i]);
    for (int i = 0; i < NU; i++) printf("u %d %.17g\n", i, u[i]);
    printf("codes %d\n", codes);
    mj_deleteData(d);
    mj_deleteModel(m);
    return 0;
}
