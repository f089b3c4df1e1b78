#!/usr/bin/env python3
"""Issue 17's propagation comparison: our DOP853 against heyoka's Taylor integrator at equal
final position error, in one run, on two problems:

  crtbp-free-return  the CRTBP 0Ai free return, TLI to EEI (5.71 d), dimensional rotating frame
                     (seed-001 Eq. 2.1): the same equations in both, errors against our DOP853
                     1e-15 reference.
  translunar-coast   seed-000's nominal coast, TLI to perilune (3.78 d), Earth-centred ICRF,
                     Earth + Moon + Sun point masses. We read the Moon and Sun from DE421 at
                     every force evaluation; heyoka gets Chebyshev series in time fitted to
                     DE421's geocentric Moon and Sun over the span (the fit's residual is
                     printed). Each integrator's error is measured against its own model's
                     reference (ours: DOP853 at 1e-15; heyoka's: heyoka at its default
                     tolerance, machine epsilon), and the distance between the two references
                     (the models' difference) is printed.

    pip install heyoka==7.13.2        # a bench dependency only: no test needs it
    cargo build --release --bin lunar-target
    python3 benches/heyoka_compare.py [crtbp-free-return|translunar-coast] [path/to/lunar-target] [--repeats N]

The problem (constants, start, span, ephemeris samples) and our reference and timings come
from `lunar-target integrators --problem P --json`, in the same run. heyoka's JIT compilation
is done once per tolerance and not timed, as our code is compiled ahead of time. For each
heyoka tolerance the script reports our DOP853 time at heyoka's error, interpolated log-log
between our tolerances, and the ratio of the two.
"""
import json
import math
import statistics
import subprocess
import sys
import time

import heyoka as hy
import numpy as np

PROBLEMS = ("crtbp-free-return", "translunar-coast")
# The coast's Chebyshev fits: the lowest degree whose largest residual over the samples is
# below this fraction of the body's distance (the Sun's 1.5e8 km leaves least squares a
# rounding floor near 1e-6 km, a relative 7e-15).
FIT_RELATIVE_RESIDUAL = 1e-13


def crtbp_system(p):
    x, y, z, vx, vy, vz = hy.make_vars("x", "y", "z", "vx", "vy", "vz")
    (xe, ye, ze), (xm, ym, zm) = p["earth_position_km"], p["moon_position_km"]
    mu_e, mu_m, w = p["gm_earth_km3_s2"], p["gm_moon_km3_s2"], p["omega_rad_s"]
    re3 = ((x - xe) ** 2 + (y - ye) ** 2 + (z - ze) ** 2) ** 1.5
    rm3 = ((x - xm) ** 2 + (y - ym) ** 2 + (z - zm) ** 2) ** 1.5
    # r'' = −μ_E r_E/r_E³ − μ_M r_M/r_M³ − 2 ω×ṙ − ω×(ω×r), ω = w ẑ.
    return [
        (x, vx), (y, vy), (z, vz),
        (vx, -mu_e * (x - xe) / re3 - mu_m * (x - xm) / rm3 + 2 * w * vy + w * w * x),
        (vy, -mu_e * (y - ye) / re3 - mu_m * (y - ym) / rm3 - 2 * w * vx + w * w * y),
        (vz, -mu_e * (z - ze) / re3 - mu_m * (z - zm) / rm3),
    ], []


def chebyshev_fit(tau, values):
    """The lowest-degree Chebyshev series in τ ∈ [−1, 1] fitting each column of `values`
    within FIT_RELATIVE_RESIDUAL of the largest distance, with its degree and largest residual."""
    limit = FIT_RELATIVE_RESIDUAL * float(np.max(np.linalg.norm(values, axis=1)))
    for degree in range(4, 60):
        coefficients = [np.polynomial.chebyshev.chebfit(tau, values[:, k], degree) for k in range(3)]
        residual = max(
            float(np.max(np.abs(np.polynomial.chebyshev.chebval(tau, c) - values[:, k])))
            for k, c in enumerate(coefficients)
        )
        if residual < limit:
            return coefficients, degree, residual
    raise RuntimeError(f"no Chebyshev fit below {limit:.1e} km up to degree 59")


def clenshaw(c, tau):
    """Σ c_k T_k(τ) as a heyoka expression (Clenshaw's recurrence)."""
    b1, b2 = 0.0 * tau, 0.0 * tau
    for ck in c[:0:-1]:
        b1, b2 = float(ck) + 2.0 * tau * b1 - b2, b1
    return float(c[0]) + tau * b1 - b2


def coast_system(p):
    x, y, z, vx, vy, vz = hy.make_vars("x", "y", "z", "vx", "vy", "vz")
    samples = p["ephemeris_samples"]
    t = np.array(samples["t_s"])
    t0, tf = p["t0_s"], p["tf_s"]
    tau_samples = 2.0 * (t - t0) / (tf - t0) - 1.0
    tau = 2.0 * (hy.time - t0) / (tf - t0) - 1.0
    fits = []
    bodies = []
    for name in ("moon_km", "sun_km"):
        coefficients, degree, residual = chebyshev_fit(tau_samples, np.array(samples[name]))
        fits.append(f"{name[:-3]} degree {degree}, residual {residual:.1e} km")
        bodies.append([clenshaw(c, tau) for c in coefficients])
    r = [x, y, z]
    r3 = (x * x + y * y + z * z) ** 1.5
    accel = [-p["gm_earth_km3_s2"] * ri / r3 for ri in r]
    for gm, body in ((p["gm_moon_km3_s2"], bodies[0]), (p["gm_sun_km3_s2"], bodies[1])):
        d = [bi - ri for bi, ri in zip(body, r)]
        d3 = (d[0] ** 2 + d[1] ** 2 + d[2] ** 2) ** 1.5
        b3 = (body[0] ** 2 + body[1] ** 2 + body[2] ** 2) ** 1.5
        # Third body, seed-000 Eq. (8): μ (d/|d|³ − r_b/|r_b|³).
        accel = [a + gm * (di / d3 - bi / b3) for a, di, bi in zip(accel, d, body)]
    return [(x, vx), (y, vy), (z, vz), (vx, accel[0]), (vy, accel[1]), (vz, accel[2])], fits


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    repeats = 51
    if "--repeats" in sys.argv:
        repeats = int(sys.argv[sys.argv.index("--repeats") + 1])
        args = [a for a in args if a != str(repeats)]
    problem = args.pop(0) if args and args[0] in PROBLEMS else PROBLEMS[0]
    binary = args[0] if args else "target/release/lunar-target"
    out = subprocess.run(
        [binary, "integrators", "--problem", problem, "--json", "--repeats", str(repeats)],
        capture_output=True, check=True, text=True,
    ).stdout
    data = json.loads(out)
    p, ref = data["problem"], data["reference"]
    system, fits = crtbp_system(p) if problem == "crtbp-free-return" else coast_system(p)
    y0 = np.array(p["state0"], dtype=float)
    r_ours = np.array(ref["state"][:3])

    def fly(ta):
        ta.time = p["t0_s"]
        ta.state[:] = y0
        start = time.perf_counter()
        result = ta.propagate_until(p["tf_s"])
        return time.perf_counter() - start, result[3]

    # The same model in both: errors against our reference. Different ephemeris
    # representations: each against its own.
    r_heyoka_ref = r_ours
    print(f"{p['description']}; {repeats} timed runs per point, medians")
    print(f"our reference: DOP853 at {ref['tolerance']:g} (±{ref['uncertainty_km']:.1e} km)")
    if fits:
        tight = hy.taylor_adaptive(system, y0, time=p["t0_s"])
        fly(tight)
        r_heyoka_ref = np.array(tight.state[:3])
        check = hy.taylor_adaptive(system, y0, tol=1e-15, time=p["t0_s"])
        fly(check)
        print("heyoka's Moon and Sun: Chebyshev fits to DE421 over the span: " + "; ".join(fits))
        print(f"heyoka's reference: its default tolerance (±{np.linalg.norm(check.state[:3] - r_heyoka_ref):.1e} km "
              f"from 1e-15); the two references differ by {np.linalg.norm(r_heyoka_ref - r_ours):.1e} km")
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

    print(f"{'heyoka tol':>10} {'steps':>6} {'error km':>10} {'heyoka µs':>10} {'DOP853 µs at that error':>24} {'DOP853/heyoka':>14}")
    for k in range(8, 16):
        tol = 10.0 ** -k
        ta = hy.taylor_adaptive(system, y0, tol=tol, time=p["t0_s"])
        runs = [fly(ta) for _ in range(repeats)]
        steps = runs[-1][1]
        error = float(np.linalg.norm(ta.state[:3] - r_heyoka_ref))
        heyoka_us = statistics.median(t for t, _ in runs) * 1e6
        ours_us = our_time_at(error) * 1e6
        print(f"{tol:>10.0e} {steps:>6} {error:>10.2e} {heyoka_us:>10.1f} {ours_us:>24.1f} {ours_us / heyoka_us:>14.2f}")
    print("our DOP853 in this run:")
    for e, t, tol in reversed(ours):
        print(f"  tol {tol:.0e}: error {e:.2e} km in {t * 1e6:.1f} µs")


if __name__ == "__main__":
    main()
