// A fixed-rate control loop around a controller exported by `timebound export`, closed on the
// exported plant model of the same scenario (plain C++11, no dependencies beyond the export).
//
//   timebound export zhao2010/case4 --case rftsc --out build/ctrl
//   cc -std=c99 -O2 -c build/ctrl/zhao2010_case4_rftsc.c -o build/ctrl/ctrl.o
//   c++ -std=c++11 -O2 -Ibuild/ctrl examples/export_loop.cpp build/ctrl/ctrl.o -lm -o loop
//   ./loop 100000            # 100000 ticks as fast as possible
//   ./loop 10000 --realtime  # one tick every Ts of wall-clock time (sleep_until)
//
// Another export: -DTB_NAME=<name> -DTB_NAME_UPPER=<NAME> -DTB_HEADER='"<name>.h"', and
// -DTB_PARAMS_STRUCT for an export with --params struct.
//
// Output (one line each): "ticks N", "t_end T", "x i VALUE" for the final plant state,
// "u i VALUE" for the last command, "max_abs_u", "codes" (OR of the step return codes), and
// "step_ns median p999" (wall-clock time per step call, measured with steady_clock).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#ifndef TB_NAME
#define TB_NAME zhao2010_case4_rftsc
#define TB_NAME_UPPER ZHAO2010_CASE4_RFTSC
#define TB_HEADER "zhao2010_case4_rftsc.h"
#endif
#include TB_HEADER

#define TB_CAT_(a, b) a##b
#define TB_CAT(a, b) TB_CAT_(a, b)
#define FN(s) TB_CAT(TB_NAME, _##s)
#define SIZE(s) TB_CAT(TB_NAME_UPPER, _##s)
typedef FN(state) State;

int main(int argc, char **argv)
{
    const long n_ticks = argc > 1 ? std::atol(argv[1]) : 10000;
    const bool realtime = argc > 2 && std::strcmp(argv[2], "--realtime") == 0;
    const double Ts = SIZE(TS);

    double x[SIZE(NX)], y[SIZE(NY)], ref[SIZE(NREF)], u[SIZE(NU)];
    FN(plant_initial_state)(x);
    State state;
    FN(plant_output)(0.0, x, y);
    FN(reference)(0.0, ref);
#ifdef TB_PARAMS_STRUCT
    FN(params) params;
    FN(default_params)(&params);
    FN(init)(&state, &params, y, ref);
#else
    FN(init)(&state, y, ref);
#endif

    std::vector<double> step_ns;
    step_ns.reserve(static_cast<size_t>(n_ticks));
    double max_u = 0.0;
    int codes = 0;
    typedef std::chrono::steady_clock Clock;
    const Clock::time_point start = Clock::now();
    for (long k = 0; k < n_ticks; k++) {
        const double t = k * Ts;  // t0 = 0, as the simulator's t0 + k Ts
        if (realtime)
            std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t)));
        FN(plant_output)(t, x, y);  // "measure"
        FN(reference)(t, ref);
        const Clock::time_point a = Clock::now();
        codes |= FN(step)(&state, t, y, ref, u);
        const Clock::time_point b = Clock::now();
        step_ns.push_back(std::chrono::duration<double, std::nano>(b - a).count());
        for (int i = 0; i < SIZE(NU); i++) max_u = std::max(max_u, std::fabs(u[i]));
        FN(plant_step)(t, x, u);  // the plant over one tick with u held
    }
    std::printf("ticks %ld\nt_end %.17g\n", n_ticks, n_ticks * Ts);
    for (int i = 0; i < SIZE(NX); i++) std::printf("x %d %.17g\n", i, x[i]);
    for (int i = 0; i < SIZE(NU); i++) std::printf("u %d %.17g\n", i, u[i]);
    std::printf("max_abs_u %.17g\ncodes %d\n", max_u, codes);
    if (!step_ns.empty()) {
        std::sort(step_ns.begin(), step_ns.end());
        const size_t n = step_ns.size();
        std::printf("step_ns %.1f %.1f\n", step_ns[n / 2], step_ns[std::min(n - 1, static_cast<size_t>(0.999 * n))]);
    }
    return codes == 0 ? 0 : 1;
}
