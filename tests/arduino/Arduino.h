// A stand-in for the Arduino core, so that examples/arduino/ compiles and runs as plain C++
// in the tests (no Arduino toolchain can be installed here): a clock the harness advances,
// and a Serial that prints to stderr.
#pragma once
#include <cstdio>

unsigned long micros();

struct SerialPort {
    void begin(long) {}
    void print(const char *s) { std::fputs(s, stderr); }
    void println(int v) { std::fprintf(stderr, "%d\n", v); }
};
extern SerialPort Serial;
