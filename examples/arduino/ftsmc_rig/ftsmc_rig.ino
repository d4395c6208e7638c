// The paper's rig loop (Amirkhani, Mobayen et al., IJARS 2019, "Experimental results"): every
// 10 ms, read the cart's encoder, step the FTSMC, write the command u (the spring base's
// displacement, m) to the actuator. The law is ftsmc's own, compiled from Rust without std
// (crates/ftsmc-ffi, header ftsmc.h): the same numbers, bit for bit, as
// ftsmc.Controller.replay and simulate(..., mode="sampled") for the same measurements.
//
// Boards: the library needs 64-bit double, so an ARM board whose double is 64-bit
// (Cortex-M4F/M7: Teensy 4, Arduino Due, Portenta; Rust target thumbv7em-none-eabihf),
// not an 8-bit AVR (whose double is 32-bit). Build the library for the board with
//   cargo build -p ftsmc-ffi --release --no-default-features --target thumbv7em-none-eabihf
// (with panic = "abort"), and link libftsmc.a into the sketch.
//
// readEncoder() and writeCommand() are the rig's: replace them with your board's encoder
// and actuator drivers.

#include <Arduino.h>
#include <math.h>

#include "ftsmc.h"

// The rig's encoder resolution (m per count) and the control period.
const double METERS_PER_COUNT = 1e-5;
const unsigned long PERIOD_US = 10000;
const double PERIOD_S = 0.01;

long readEncoder();           // the cart's position, in encoder counts
void writeCommand(double u);  // the spring base's displacement u (m), to the actuator

static FtsmcController controller;  // static storage: the library never allocates
static unsigned long next_us;
static unsigned long k = 0;          // control instants so far: t_k = k * PERIOD_S
static double x1m_prev;

void setup() {
    Serial.begin(115200);
    FtsmcParams params;
    ftsmc_params_default(&params);
    // No accelerometer on the rig: sigma's s-dot from the nominal model.
    ftsmc_params_set_choice(&params, "accel", "model");
    // Tuned gains go here, e.g. from ftsmc tune's best.toml: ftsmc_params_set(&params, "chi", 5.0);
    int rc = ftsmc_controller_init(&controller, "ftsmc", &params, PERIOD_S);
    if (rc != FTSMC_OK) {
        Serial.print("ftsmc_controller_init failed: ");
        Serial.println(rc);
        while (true) {
        }
    }
    x1m_prev = readEncoder() * METERS_PER_COUNT;
    next_us = micros();
}

void loop() {
    if ((long)(micros() - next_us) < 0) {
        return;  // not yet time
    }
    next_us += PERIOD_US;
    double t = k * PERIOD_S;
    double x1m = readEncoder() * METERS_PER_COUNT;
    double x2m = (x1m - x1m_prev) / PERIOD_S;  // velocity by backward difference
    x1m_prev = x1m;
    double u;
    int status = ftsmc_controller_step(&controller, t, x1m, x2m, NAN, &u);
    writeCommand(u);
    if (status != FTSMC_STEP_STATUS_OK) {
        Serial.print("ftsmc step status ");
        Serial.println(status);
    }
    k++;
}
