/* Replay a recorded measurement sequence through an ftsmc controller, from C.
 *
 *   replay LAW PERIOD [NAME=VALUE ...] < measurements
 *
 * Each line of the input is "t x1m x2m accel" (any strtod format; hex floats are exact);
 * each line of the output is "u status", u as a hex float (%a), so a comparison is bit for bit.
 * A VALUE that does not parse as a number is a choice option (accel=model).
 * Build: cc -std=c11 -I crates/ftsmc-ffi/include examples/c/replay.c target/release/libftsmc.a -lm -lpthread -ldl
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ftsmc.h"

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s LAW PERIOD [NAME=VALUE ...] < measurements\n", argv[0]);
        return 2;
    }
    FtsmcParams params;
    ftsmc_params_default(&params);
    for (int i = 3; i < argc; i++) {
        char name[64];
        const char *eq = strchr(argv[i], '=');
        if (eq == NULL || (size_t)(eq - argv[i]) >= sizeof name) {
            fprintf(stderr, "bad argument %s: expected NAME=VALUE\n", argv[i]);
            return 2;
        }
        memcpy(name, argv[i], (size_t)(eq - argv[i]));
        name[eq - argv[i]] = '\0';
        char *end;
        double value = strtod(eq + 1, &end);
        int rc = (*end == '\0' && end != eq + 1) ? ftsmc_params_set(&params, name, value)
                                                 : ftsmc_params_set_choice(&params, name, eq + 1);
        if (rc != FTSMC_OK) {
            fprintf(stderr, "parameter %s: error %d\n", argv[i], rc);
            return 3;
        }
    }
    FtsmcController controller;
    int rc = ftsmc_controller_init(&controller, argv[1], &params, strtod(argv[2], NULL));
    if (rc != FTSMC_OK) {
        fprintf(stderr, "controller: error %d\n", rc);
        return 3;
    }
    char line[512];
    while (fgets(line, sizeof line, stdin) != NULL) {
        char *p = line;
        double in[4];
        for (int k = 0; k < 4; k++) {
            in[k] = strtod(p, &p);
        }
        double u;
        int status = ftsmc_controller_step(&controller, in[0], in[1], in[2], in[3], &u);
        printf("%a %d\n", u, status);
    }
    return 0;
}
