/* The cost of one ftsmc_controller_step from C, per law: 7 rounds of 10^6 steps each, the
 * median, min and max ns per step. Build and run (after cargo build -p ftsmc-ffi --release):
 *   cc -O2 -std=c11 -I crates/ftsmc-ffi/include benches/step_speed.c target/release/libftsmc.a \
 *      -lm -lpthread -ldl -o /tmp/step_speed && /tmp/step_speed                                    */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "ftsmc.h"

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

static int by_value(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(void) {
    const char *laws[] = {"ftsmc", "pid", "smc", "ntsmc", "sta"};
    enum { ROUNDS = 7, STEPS = 1000000 };
    FtsmcParams params;
    ftsmc_params_default(&params);
    ftsmc_params_set_choice(&params, "accel", "model");
    double sink = 0.0;
    for (int l = 0; l < 5; l++) {
        FtsmcController c;
        if (ftsmc_controller_init(&c, laws[l], &params, 0.01) != FTSMC_OK) return 1;
        double per_step[ROUNDS];
        for (int r = 0; r < ROUNDS; r++) {
            ftsmc_controller_reset(&c);
            double t0 = now_ns();
            for (int k = 0; k < STEPS; k++) {
                double t = (k % 4000) * 0.01, u;
                ftsmc_controller_step(&c, t, 0.02 * sin(0.9 * t), 0.0, NAN, &u);
                sink += u;
            }
            per_step[r] = (now_ns() - t0) / STEPS;
        }
        qsort(per_step, ROUNDS, sizeof per_step[0], by_value);
        printf("%-6s median %6.1f ns/step (min %6.1f, max %6.1f), %d rounds of %d steps\n", laws[l], per_step[ROUNDS / 2],
               per_step[0], per_step[ROUNDS - 1], ROUNDS, STEPS);
    }
    return sink == 12345.0;  /* keeps the loop from being optimised away */
}
