/* Per-call time of an exported law's <name>_step in a closed loop on the exported plant model.
   Built by benchmarks/export_step.py with -DTB_NAME=<name> -DTB_NAME_UPPER=<NAME> -DTB_HEADER='"<name>.h"'.

   Usage: bench N  -> two lines "all median_ns p999_ns max_ns n_calls codes" and
   "uninterrupted ...": every call timed with CLOCK_MONOTONIC; the second line keeps only the
   calls during which the process was not switched out (getrusage context-switch counts read
   just before and just after the timed window, outside it), i.e. what the call costs on a core
   the loop owns. A third line "control ..." times, in a second closed loop, a register-only spin
   calibrated to the step's median instead of the step: its tail is the machine's noise for a
   window of that length (no code or data of the law involved; calls switched out left out, as
   in the second line). A last line "timer median_ns" is
   the cost of an empty timed window (included in every figure). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <time.h>
#include TB_HEADER

#define TB_CAT_(a, b) a##b
#define TB_CAT(a, b) TB_CAT_(a, b)
#define FN(s) TB_CAT(TB_NAME, _##s)
#define SIZE(s) TB_CAT(TB_NAME_UPPER, _##s)

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static long switches(void)
{
    struct rusage r;
    getrusage(RUSAGE_SELF, &r);
    return r.ru_nvcsw + r.ru_nivcsw;
}

static double spin(long iters)
{
    volatile double acc = 1.0;
    long i;
    for (i = 0; i < iters; i++) acc = acc * 0.999999 + 1e-9;
    return acc;
}

static int cmp(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void report(const char *what, double *v, long n, int codes)
{
    qsort(v, (size_t)n, sizeof(double), cmp);
    printf("%s %.1f %.1f %.1f %ld %d\n", what, v[n / 2], v[(long)(0.999 * (double)n)], v[n - 1], n, codes);
}

/* the plant at its initial state, its output and the reference at t = 0, and the law
   initialised from them (with its default parameters when they are a struct) */
static void start_loop(double *x, double *y, double *ref, FN(state) *st)
{
    FN(plant_initial_state)(x);
    FN(plant_output)(0.0, x, y);
    FN(reference)(0.0, ref);
#ifdef TB_PARAMS_STRUCT
    { FN(params) p; FN(default_params)(&p); FN(init)(st, &p, y, ref); }
#else
    FN(init)(st, y, ref);
#endif
}

int main(int argc, char **argv)
{
    const long n = argc > 1 ? atol(argv[1]) : 1000000;
    double *all = malloc(sizeof(double) * (size_t)n), *quiet = malloc(sizeof(double) * (size_t)n);
    double x[SIZE(NX)], y[SIZE(NY)], ref[SIZE(NREF)], u[SIZE(NU)];
    FN(state) st;
    int codes = 0;
    long k, n_quiet = 0;
    start_loop(x, y, ref, &st);
    for (k = 0; k < n; k++) {
        const double t = k * SIZE(TS);
        double a, b;
        long s0, s1;
        FN(plant_output)(t, x, y);
        FN(reference)(t, ref);
        s0 = switches();
        a = now_ns();
        codes |= FN(step)(&st, t, y, ref, u);
        b = now_ns();
        s1 = switches();
        all[k] = b - a;
        if (s1 == s0) quiet[n_quiet++] = b - a;
        FN(plant_step)(t, x, u);
    }
    report("all", all, n, codes);
    report("uninterrupted", quiet, n_quiet, codes);
    {
        /* the control: spin iterations for the step's median, then the same closed loop with the spin timed */
        const double median = quiet[n_quiet / 2];
        long iters = 1000, j;
        double a = now_ns(), b;
        spin(iters);
        b = now_ns();
        for (j = 0; j < 5; j++) {
            iters = (long)((double)iters * median / (b - a > 1.0 ? b - a : 1.0)) + 1;
            a = now_ns();
            spin(iters);
            b = now_ns();
        }
        start_loop(x, y, ref, &st);
        n_quiet = 0;
        for (k = 0; k < n; k++) {
            const double t = k * SIZE(TS);
            long s0, s1;
            FN(plant_output)(t, x, y);
            FN(reference)(t, ref);
            s0 = switches();
            a = now_ns();
            spin(iters);
            b = now_ns();
            s1 = switches();
            if (s1 == s0) quiet[n_quiet++] = b - a;
            FN(step)(&st, t, y, ref, u);
            FN(plant_step)(t, x, u);
        }
        report("control", quiet, n_quiet, 0);
    }
    for (k = 0; k < n; k++) {
        const double a = now_ns();
        all[k] = now_ns() - a;
    }
    qsort(all, (size_t)n, sizeof(double), cmp);
    printf("timer %.1f\n", all[n / 2]);
    free(all);
    free(quiet);
    return 0;
}
