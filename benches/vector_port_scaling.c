/* How well this machine's two cores scale on code that keeps the AVX-512 ports busy,
 * against code bound by one chain's latency: the ceiling for the sweep's 2-thread
 * scaling figure (see issue 3's closing notes).
 *
 *   gcc -O2 -mavx512f -mfma -o /tmp/fma benches/vector_port_scaling.c
 *   /tmp/fma; (taskset -c 0 /tmp/fma & taskset -c 1 /tmp/fma & wait)          # 12 independent FMA chains
 *   gcc -O2 -mavx512f -mfma -DLATENCY -o /tmp/lat benches/vector_port_scaling.c
 *   /tmp/lat; (taskset -c 0 /tmp/lat & taskset -c 1 /tmp/lat & wait)          # one chain
 *
 * Two-core throughput ratio = 2 × (time alone) / (slower time of the two together).
 */
#include <immintrin.h>
#include <stdio.h>
#include <time.h>
int main(int argc, char** argv) {
    __m512d a[12]; __m512d m = _mm512_set1_pd(0.999999), c = _mm512_set1_pd(1e-7);
    for (int i = 0; i < 12; i++) a[i] = _mm512_set1_pd(i);
    struct timespec t0, t1; clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long n = 0; n < 200000000; n++) {
#ifdef LATENCY
        a[0] = _mm512_fmadd_pd(a[0], m, c); a[0] = _mm512_fmadd_pd(a[0], m, c);
#else
        for (int i = 0; i < 12; i++) a[i] = _mm512_fmadd_pd(a[i], m, c);
#endif
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double s = 0; for (int i = 0; i < 12; i++) s += _mm512_reduce_add_pd(a[i]);
    printf("%.3f s (%g)\n", (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec), s);
}
