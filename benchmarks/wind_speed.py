"""Speed of the wind SR-UKF: compiled steps per second, side by side with filterpy's
UnscentedKalmanFilter on the same model and data, and a 1-hour 100 Hz log filtered and
smoothed.

Data: a simulated circling flight (hw_sim.flight, 150 s at 100 Hz, constant wind, a thermal,
light turbulence). The comparison model is the 6-state wind model (u, v, w, wind NED; fixed
airspeed scale) with 4 measurements at every step (GPS velocity held between fixes, pitot
airspeed), no gating, no mean-state option, the same sigma points (alpha 1, beta 2, kappa 0)
and the same noise, so that both filters compute the same numbers (their largest difference
is printed). Times are CPU seconds of this process (``time.process_time``), best of
``--repeat``; the machine may be shared, so the wall-clock figure is printed too.

    python benchmarks/wind_speed.py [--filterpy-steps 3000] [--repeat 5]

Goals (issue 7): >= 250,000 steps/s, >= 40 x filterpy, 1 hour at 100 Hz filtered and smoothed
in < 5 s after the first run (numba's cache on disk). Exit status 0 if all are met.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import pandas as pd
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from estimation import wind
from estimation.wind import model
from estimation.wind.estimate import run_filter, setup
from estimation.wind.inputs import prepare
from estimation.wind.options import WindOptions
from hw_sim.flight import Phase, Plan, ThermalSpec, WindSpec, simulate

PLAN = Plan(name="benchmark circles", start_altitude_agl_m=150.0, start_airspeed_m_s=12.0,
            wind=WindSpec(north_m_s=-2.0, east_m_s=3.0, turbulence_w20_m_s=2.0),
            phases=(Phase("cruise", 5.0, airspeed_m_s=12.0, heading_deg=0.0),
                    Phase("circle", 145.0, airspeed_m_s=12.0, bank_deg=30.0, throttle=0.5,
                          thermal=ThermalSpec(updraft_m_s=2.0, radius_m=60.0))))


def _best(fn, repeat: int) -> tuple[float, float]:
    """(best CPU seconds, wall seconds of that run) of ``fn()``."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        c1, w1 = time.process_time(), time.perf_counter()
        best = min(best, (c1 - c0, w1 - w0))
    return best


def filterpy_run(cfg, prep, steps: int) -> tuple[np.ndarray, np.ndarray, float]:
    """filterpy's UKF on the first ``steps`` rows: states, covariances, CPU seconds."""
    n = cfg.n
    pts = MerweScaledSigmaPoints(n, alpha=cfg.weights.alpha, beta=cfg.weights.beta,
                                 kappa=cfg.weights.kappa)

    def fx(x, dt, u):
        return model.fx(x[None, :], u, dt)[0]

    def hx(x, u):
        return model.hx(x[None, :], u, cfg.gain)[0, :4]

    ukf = UnscentedKalmanFilter(n, 4, 0.01, hx, fx, pts)
    ukf.x = prep.x0.copy()
    ukf.P = prep.s0 @ prep.s0.T
    ukf.R = cfg.r[:4, :4]
    xs, ps = [ukf.x.copy()], [ukf.P.copy()]
    t, u, z = prep.t, prep.u, prep.z
    c0 = time.process_time()
    for k in range(1, steps):
        dt = t[k] - t[k - 1]
        g = model.sqrt_q(u[k - 1], dt, cfg.params)
        ukf.Q = g @ g.T
        ukf.predict(dt=dt, u=u[k - 1])
        ukf.update(z[k, :4], u=u[k])
        xs.append(ukf.x.copy())
        ps.append(ukf.P.copy())
    return np.array(xs), np.array(ps), time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--filterpy-steps", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    run = simulate(PLAN, seed=args.seed)
    log = run.log
    opts = WindOptions(estimate_scale=False, estimate_heading=False, estimate_bias=False,
                       sideslip=False,
                       gate_prob=None, mean_state=False, gps_latency_s=0.1,
                       airspeed_scale=1.0 / 1.04)
    prep = prepare(log, opts, aoa=False)
    z = prep.z.copy()
    z[:, 0:3] = pd.DataFrame(z[:, 0:3]).ffill().bfill().to_numpy()  # 4 measurements/step
    z[0, :] = np.nan  # filterpy starts with a prediction: step 0 has no update
    prep = dataclasses.replace(prep, z=z)
    cfg = setup(opts)
    run_filter(cfg, prep, "numba")  # load from numba's cache (or compile) once
    steps = prep.t.size - prep.start
    cpu, wall = _best(lambda: run_filter(cfg, prep, "numba"), args.repeat)
    ours = steps / cpu
    mine = run_filter(cfg, prep, "numba")
    nfp = min(args.filterpy_steps, steps)
    fx_, fp_, fcpu = filterpy_run(cfg, prep, nfp)
    theirs = (nfp - 1) / fcpu
    dx = float(np.max(np.abs(mine.x[:nfp] - fx_)))
    dp = float(np.max(np.abs(mine.p[:nfp] - fp_)))
    print(f"6-state wind model, 4 measurements per step, {steps} steps (numba, CPU time):")
    print(f"  benchctl SR-UKF  {ours:12,.0f} steps/s   ({cpu / steps * 1e6:.2f} us/step; wall "
          f"{steps / wall:,.0f} steps/s)")
    print(f"  filterpy UKF     {theirs:12,.0f} steps/s   ({nfp - 1} steps)")
    print(f"  ratio            {ours / theirs:12.0f} x")
    print(f"  same numbers:    max |dx| = {dx:.2e}, max |dP| = {dp:.2e} over {nfp} steps")

    reps = int(np.ceil(3600.0 / (log.index[-1] + 0.01)))
    span = float(log.index[-1]) + 0.01
    parts = []
    for i in range(reps):
        part = log.copy()
        part.index = part.index + i * span
        parts.append(part)
    hour = pd.concat(parts).iloc[: 360_000]
    hour.index.name = "time_s"
    c0, w0 = time.process_time(), time.perf_counter()
    wind.estimate(hour.iloc[:1000], smooth=True, aoa=True)
    first = (time.process_time() - c0, time.perf_counter() - w0)
    hcpu, hwall = _best(lambda: wind.estimate(hour, smooth=True, aoa=True, gps_latency_s=0.1,
                                              aoa_offset_rad=0.035), max(args.repeat // 2, 1))
    h_est = wind.estimate(hour, aoa=True, gps_latency_s=0.1, aoa_offset_rad=0.035)
    nx = h_est.filtered.x.shape[1]
    names = ", ".join(n for n, on in (("pitot gain", h_est.options.estimate_scale),
                                      ("heading offset", h_est.options.estimate_heading)) if on)
    print(f"1-hour 100 Hz log ({len(hour)} rows), {nx} states (defaults: u, v, w, wind, "
          f"{names}), AoA, filter + "
          f"smoother: "
          f"{hcpu:.2f} s CPU ({hwall:.2f} s wall); this process's first call (numba cache "
          f"load) {first[1]:.2f} s")
    ok = ours >= 250_000 and ours / theirs >= 40 and hcpu < 5.0 and dx < 1e-6 and dp < 1e-6
    print("goals (>= 250,000 steps/s, >= 40 x filterpy, 1 h < 5 s, same numbers):",
          "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
