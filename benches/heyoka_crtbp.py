#!/usr/bin/env python3
"""Issue 17's propagation comparison: our DOP853 against heyoka's Taylor integrator on the CRTBP
0Ai free return, TLI to EEI (5.71 d), at equal final position error, in one run.

    pip install heyoka==7.13.2        # a bench dependency only: no test needs it
    cargo build --release --bin lunar-target
    python3 benches/heyoka_crtbp.py [path/to/lunar-target] [--repeats N]

The problem (constants, start, span) and the reference end state (DOP853 at 1e-15) come from
`lunar-target integrators --problem crtbp-free-return --json`, which also times our integrators
in the same run. heyoka integrates the same dimensional rotating-frame equations (seed-001
Eq. 2.1); its JIT compilation is done once per tolerance and not timed, as our code is compiled
ahead of time. For each heyoka tolerance the script reports our DOP853 time at heyoka's error,
interpolated log-log between our tolerances, and the ratio of the two.
"""
import json
import math
import statistics
import subprocess
import sys
import time

import heyoka as hy
import numpy as np


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    binary = args[0] if args else "target/release/lunar-target"
    repeats = 51
    if "--repeats" in sys.argv:
        repeats = int(sys.argv[sys.argv.index("--repeats") + 1])
    out = subprocess.run(
        [binary, "integrators", "--problem", "crtbp-free-return", "--json", "--repeats", str(repeats)],
        capture_output=True, check=True, text=True,
    ).stdout
    data = json.loads(out)
    p, ref = data["problem"], data["reference"]
    x, y, z, vx, vy, vz = hy.make_vars("x", "y", "z", "vx", "vy", "vz")
    (xe, ye, ze), (xm, ym, zm) = p["earth_position_km"], p["moon_position_km"]
    mu_e, mu_m, w = p["gm_earth_km3_s2"], p["gm_moon_km3_s2"], p["omega_rad_s"]
    re3 = ((x - xe) ** 2 + (y - ye) ** 2 + (z - ze) ** 2) ** 1.5
    rm3 = ((x - xm) ** 2 + (y - ym) ** 2 + (z - zm) ** 2) ** 1.5
    # r'' = −μ_E r_E/r_E³ − μ_M r_M/r_M³ − 2 ω×ṙ − ω×(ω×r), ω = w ẑ.
    system = [
        (x, vx), (y, vy), (z, vz),
        (vx, -mu_e * (x - xe) / re3 - mu_m * (x - xm) / rm3 + 2 * w * vy + w * w * x),
        (vy, -mu_e * (y - ye) / re3 - mu_m * (y - ym) / rm3 - 2 * w * vx + w * w * y),
        (vz, -mu_e * (z - ze) / re3 - mu_m * (z - zm) / rm3),
    ]
    y0 = np.array(p["state0"], dtype=float)
    r_ref = np.array(ref["state"][:3])
    ours = sorted(
        ((r["position_error_km"], r["median_time_s"], r["tolerance"]) for r in data["rows"] if r["method"] == "dop853"),
        reverse=True,
    )

    def our_time_at(error_km):
        for (e1, t1, _), (e2, t2, _) in zip(ours, ours[1:]):
            if e2 <= error_km <= e1:
                f = (math.log(error_km) - math.log(e1)) / (math.log(e2) - math.log(e1))
                return math.exp(math.log(t1) + f * (math.log(t2) - math.log(t1)))
        return float("nan")

    print(f"CRTBP 0Ai free return, {(p['tf_s'] - p['t0_s']) / 86400:.4f} d; reference DOP853 at "
          f"{ref['tolerance']:g} (±{ref['uncertainty_km']:.1e} km); {repeats} timed runs per point, medians")
    print(f"{'heyoka tol':>10} {'steps':>6} {'error km':>10} {'heyoka µs':>10} {'DOP853 µs at that error':>24} {'DOP853/heyoka':>14}")
    for k in range(8, 16):
        tol = 10.0 ** -k
        ta = hy.taylor_adaptive(system, y0, tol=tol, time=p["t0_s"])
        times, steps = [], 0
        for _ in range(repeats):
            ta.time = p["t0_s"]
            ta.state[:] = y0
            start = time.perf_counter()
            result = ta.propagate_until(p["tf_s"])
            times.append(time.perf_counter() - start)
            steps = result[3]
        error = float(np.linalg.norm(ta.state[:3] - r_ref))
        heyoka_us = statistics.median(times) * 1e6
        ours_us = our_time_at(error) * 1e6
        print(f"{tol:>10.0e} {steps:>6} {error:>10.2e} {heyoka_us:>10.1f} {ours_us:>24.1f} {ours_us / heyoka_us:>14.2f}")
    print("our DOP853 in this run:")
    for e, t, tol in reversed(ours):
        print(f"  tol {tol:.0e}: error {e:.2e} km in {t * 1e6:.1f} µs")


if __name__ == "__main__":
    main()
