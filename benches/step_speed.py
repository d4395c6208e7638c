"""The cost of one ``ftsmc.Controller.step`` call from Python, per law (timeit: 7 rounds of 10^5 calls).

python3 benches/step_speed.py
"""

from __future__ import annotations

import statistics
import timeit

import ftsmc


def main() -> None:
    for law in ftsmc.CONTROLLERS:
        c = ftsmc.Controller(law, period=0.01, accel="model") if law == "ftsmc" else ftsmc.Controller(law, period=0.01)
        n = 100_000
        timer = timeit.Timer("step(1.0, 0.01, 0.0)", globals={"step": c.step})
        rounds = [t / n * 1e6 for t in timer.repeat(number=n, repeat=7)]
        print(
            f"{law:6s} median {statistics.median(rounds):.3f} us/call (min {min(rounds):.3f}, max {max(rounds):.3f}); "
            f"{100 * statistics.median(rounds) * 1e-6 / 0.01:.4f} % of a 10 ms period"
        )


if __name__ == "__main__":
    main()
