#!/usr/bin/env python3
"""Peer timings for the axlediag model bench: the same Eq. 4 (4-state, sine stiffness, 4 error
harmonics, dead zone, paper damping; ../shared/reference/README.md) integrated with classical RK4
at 5 µs as (1) a plain numpy/Python loop, (2) numba, and (3) scipy solve_ivp (RK45 and DOP853).

Usage: pip install numpy scipy numba && python3 tools/peer_rk4.py
Prints steps per second for each; compare with `cargo bench --bench model -- rk4` in the same session.
"""
import math
import sys
import time

import numpy as np

LP, LG, JP, JG, Z1 = 13.029e-3, 62.248e-3, 0.0005, 0.0125, 9
K0, ALPHA, ZETA = 2.0e8, 0.15, 0.05
EN = np.array([24e-6 / n for n in range(1, 5)])
PHI = np.array([0.0, 0.7, 1.9, 4.1])
ME = 1.0 / (LP**2 / JP + LG**2 / JG)
CM = 2 * ZETA * math.sqrt(K0 * ME)


def make(n_rpm, tp, b):
    wm = Z1 * 2 * math.pi * n_rpm / 60.0
    tg = tp * LG / LP
    return wm, tg, b


def rhs(t, y, wm, tp, tg, b):
    e = 0.0
    ed = 0.0
    for i in range(4):
        ph = (i + 1) * wm * t + PHI[i]
        e += EN[i] * math.cos(ph)
        ed -= (i + 1) * wm * EN[i] * math.sin(ph)
    k = K0 * (1 + ALPHA * math.cos(wm * t))
    x = LP * y[0] - LG * y[2] - e
    xd = LP * y[1] - LG * y[3] - ed
    h = 0.5 * b
    f = x - h if x > h else (x + h if x < -h else 0.0)
    F = k * f + CM * xd
    return np.array([y[1], (tp - F * LP) / JP, y[3], (-tg + F * LG) / JG])


def y0(n_rpm, tp, b):
    wm, tg, _ = make(n_rpm, tp, b)
    fm = ME * (LP * tp / JP + LG * tg / JG)
    x0 = b / 2 + fm / K0
    e0 = float(np.sum(EN * np.cos(PHI)))
    ed0 = float(-np.sum(np.arange(1, 5) * wm * EN * np.sin(PHI)))
    wp = 2 * math.pi * n_rpm / 60
    return np.array([(x0 + e0) / LP, wp, 0.0, (LP * wp - ed0) / LG])


def rk4_numpy(n_steps, n_rpm=2304.0, tp=76.5, b=1e-5, h=5e-6):
    wm, tg, _ = make(n_rpm, tp, b)
    y = y0(n_rpm, tp, b)
    for i in range(n_steps):
        t = i * h
        k1 = rhs(t, y, wm, tp, tg, b)
        k2 = rhs(t + h / 2, y + h / 2 * k1, wm, tp, tg, b)
        k3 = rhs(t + h / 2, y + h / 2 * k2, wm, tp, tg, b)
        k4 = rhs(t + h, y + h * k3, wm, tp, tg, b)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def timed(name, fn, steps):
    t0 = time.perf_counter()
    fn(steps)
    dt = time.perf_counter() - t0
    print(f"{name:<34} {steps:>9} steps in {dt:8.3f} s: {steps / dt / 1e6:8.3f} M steps/s")
    return steps / dt


def main():
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}")
    timed("numpy/Python loop RK4", rk4_numpy, 20_000)
    try:
        import numba

        en, phi = EN.copy(), PHI.copy()

        @numba.njit(cache=False)
        def rk4_numba(n_steps, y, wm, tp, tg, b, h):
            def f(t, y):
                e = 0.0
                ed = 0.0
                for i in range(4):
                    ph = (i + 1) * wm * t + phi[i]
                    e += en[i] * math.cos(ph)
                    ed -= (i + 1) * wm * en[i] * math.sin(ph)
                k = K0 * (1 + ALPHA * math.cos(wm * t))
                x = LP * y[0] - LG * y[2] - e
                xd = LP * y[1] - LG * y[3] - ed
                hb = 0.5 * b
                fx = x - hb if x > hb else (x + hb if x < -hb else 0.0)
                F = k * fx + CM * xd
                return np.array([y[1], (tp - F * LP) / JP, y[3], (-tg + F * LG) / JG])

            for i in range(n_steps):
                t = i * h
                k1 = f(t, y)
                k2 = f(t + h / 2, y + h / 2 * k1)
                k3 = f(t + h / 2, y + h / 2 * k2)
                k4 = f(t + h, y + h * k3)
                y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            return y

        wm, tg, _ = make(2304.0, 76.5, 1e-5)
        yy = y0(2304.0, 76.5, 1e-5)
        rk4_numba(10, yy, wm, 76.5, tg, 1e-5, 5e-6)  # compile
        print(f"numba {numba.__version__}")
        timed("numba RK4", lambda n: rk4_numba(n, yy, wm, 76.5, tg, 1e-5, 5e-6), 2_000_000)
    except ImportError:
        print("numba not installed: pip install numba")
    try:
        import scipy
        from scipy.integrate import solve_ivp

        wm, tg, _ = make(2304.0, 76.5, 1e-5)
        yy = y0(2304.0, 76.5, 1e-5)
        print(f"scipy {scipy.__version__}")
        for method, rtol in [("RK45", 1e-8), ("DOP853", 1e-10)]:
            t_end = 0.02
            t0 = time.perf_counter()
            sol = solve_ivp(lambda t, y: rhs(t, y, wm, 76.5, tg, 1e-5), (0, t_end), yy, method=method, rtol=rtol, atol=1e-12)
            dt = time.perf_counter() - t0
            eq = t_end / 5e-6
            print(f"scipy solve_ivp {method} rtol {rtol:g}      {t_end} s simulated in {dt:8.3f} s: {eq / dt / 1e6:8.4f} M RK4-step-equivalents/s ({sol.t.size} steps)")
    except ImportError:
        print("scipy not installed: pip install scipy")


if __name__ == "__main__":
    main()
