/* Per-call time of an exported law's <name>_step in a closed loop on the exported plant model.
   Built by benchmarks/export_step.py with -DTB_NAME=<name> -DTB_NAME_UPPER=<NAME> -DTB_HEADER='"<name>.h"'.
   Usage: bench N  -> prints "median_ns p999_ns max_ns timer_ns codes" (timer_ns: the median
   cost of an empty pair of clock_gettime calls, included in the figures). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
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

static int cmp(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    const long n = argc > 1 ? atol(argv[1]) : 1000000;
    double *d = malloc(sizeof(double) * (size_t)n), *e = malloc(sizeof(double) * (size_t)n);
    double x[SIZE(NX)], y[SIZE(NY)], ref[SIZE(NREF)], u[SIZE(NU)];
    FN(state) st;
    int codes = 0;
    long k;
    FN(plant_initial_state)(x);
    FN(plant_output)(0.0, x, y);
    FN(reference)(0.0, ref);
#ifdef TB_PARAMS_STRUCT
    { FN(params) p; FN(default_params)(&p); FN(init)(&st, &p, y, ref); }
#else
    FN(init)(&st, y, ref);
#endif
    for (k = 0; k < n; k++) {
        const double t = k * SIZE(TS);
        double a, b;
        FN(plant_output)(t, x, y);
        FN(reference)(t, ref);
        a = now_ns();
        codes |= FN(step)(&st, t, y, ref, u);
        b = now_ns();
        d[k] = b - a;
        FN(plant_step)(t, x, u);
    }
    for (k = 0; k < n; k++) {
        const double a = now_ns();
        e[k] = now_ns() - a;
    }
    qsort(d, (size_t)n, sizeof(double), cmp);
    qsort(e, (size_t)n, sizeof(double), cmp);
    printf("%.1f %.1f %.1f %.1f %d\n", d[n / 2], d[(long)(0.999 * (double)n)], d[n - 1], e[n / 2], codes);
    free(d);
    free(e);
    return 0;
}
