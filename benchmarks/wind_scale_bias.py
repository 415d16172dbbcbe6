"""Where the wind filter's airspeed-scale bias on campaign flights comes from: ablations.

    python benchmarks/wind_scale_bias.py [--flights 3] [--variants base nobias ...]

The campaign's pooled polars (issue 22) are biased by about 1 % because the wind filter's
airspeed scale comes out 0.4-0.7 % high on every flight, 5-10 pooled standard errors. This
script simulates the first ``--flights`` flights of ``hw_sim.campaign.campaign_flights``
(10 min each, 3 aircraft, sheared wind; no turbulence, no thermal) with one change to the
simulated sensors or to the filter per variant, runs :func:`estimation.wind.estimate`
(smoothed, the GPS latency stated as in the campaign manifest, defaults otherwise) and prints,
per flight, the mean airspeed error against the simulator's truth over the airborne rows
after 30 s, in percent. Each variant takes about 10 s per flight.

Variants: ``base``; ``nobias`` (no accelerometer or gyro bias drawn), ``k1`` (pitot scale 1),
``noatt`` (no attitude noise), ``nolat`` (no GPS latency, none stated), ``quiet`` (all of
these and near-noiseless GPS and pitot), ``gps20`` (GPS at 20 Hz), ``vane`` (the AoA vane
used, its offset stated); filter options: ``estbias`` (IMU bias states), ``noheading`` (no
heading-offset state), ``nosideslip`` (no zero-sideslip pseudo-measurement), ``meanstate0``
(weighted-mean prediction), ``accel01`` (model-error accel noise 0.1 instead of 0.5),
``pitot015`` (the pitot's noise stated at its true 0.15 m/s instead of 0.3), and that without
the zero-sideslip pseudo-measurement (``pitot015nossa``) or with wind walks of 0.1
(``pitot015walk01``), with a noiseless IMU and attitude (``pitot015imu0``) or a noiseless
pitot (``pitot015pitot0``); ``rows5``, ``pitot015rows5`` and ``vanerows5``: the same with
the air data fused as means of 5 rows (``air_data_rows = 5``).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from estimation import wind
from hw_sim.campaign import AIRCRAFT, campaign_flights
from hw_sim.flight import SensorConfig, SimConfig, simulate

QUIET = dict(gyro_noise_rad_s=0.0, gyro_bias_sigma_rad_s=0.0, accel_noise_m_s2=0.0,
             accel_bias_sigma_m_s2=0.0, attitude_noise_rad=0.0, gps_latency_s=0.0,
             gps_vel_noise_h_m_s=0.001, gps_vel_noise_v_m_s=0.001, pitot_noise_m_s=0.001)
#: name -> (SensorConfig changes, estimate() options on top of the stated GPS latency)
VARIANTS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    "base": ({}, {}),
    "nobias": (dict(accel_bias_sigma_m_s2=0.0, gyro_bias_sigma_rad_s=0.0), {}),
    "k1": (dict(pitot_scale=1.0), {}),
    "noatt": (dict(attitude_noise_rad=0.0), {}),
    "nolat": (dict(gps_latency_s=0.0), {}),
    "quiet": (QUIET, {}),
    "gps20": (dict(gps_rate_hz=20.0), {}),
    "vane": ({}, dict(aoa=True)),
    "estbias": ({}, dict(estimate_bias=True)),
    "noheading": ({}, dict(estimate_heading=False)),
    "nosideslip": ({}, dict(sideslip=False)),
    "meanstate0": ({}, dict(mean_state=False)),
    "accel01": ({}, dict(accel_std_m_s2_sqrt_s=0.1)),
    "pitot015": ({}, dict(airspeed_std_m_s=0.15)),
    "pitot015nossa": ({}, dict(airspeed_std_m_s=0.15, sideslip=False)),
    "pitot015walk01": ({}, dict(airspeed_std_m_s=0.15, wind_walk_h_m_s_sqrt_s=0.1,
                                wind_walk_d_m_s_sqrt_s=0.1)),
    "pitot015imu0": (dict(gyro_noise_rad_s=0.0, gyro_bias_sigma_rad_s=0.0, accel_noise_m_s2=0.0,
                          accel_bias_sigma_m_s2=0.0, attitude_noise_rad=0.0),
                     dict(airspeed_std_m_s=0.15)),
    "pitot015pitot0": (dict(pitot_noise_m_s=0.001), dict(airspeed_std_m_s=0.15)),
    "rows5": ({}, dict(air_data_rows=5)),
    "pitot015rows5": ({}, dict(airspeed_std_m_s=0.15, air_data_rows=5)),
    "vanerows5": ({}, dict(aoa=True, air_data_rows=5)),
}
CONVERGED_S = 30.0


def airspeed_error_pct(spec: Any, sensors: dict[str, Any], options: dict[str, Any]) -> float:
    """Mean estimated/true airspeed - 1 (%) of one simulated campaign flight."""
    cfg = SensorConfig(**sensors)
    run = simulate(spec.plan(), SimConfig(airframe=AIRCRAFT[spec.aircraft], sensors=cfg),
                   seed=spec.seed)
    opts = dict(gps_latency_s=cfg.gps_latency_s, **options)
    if opts.get("aoa"):
        opts["aoa_offset_rad"] = cfg.aoa_offset_rad
    est = wind.estimate(run.log, smooth=True, **opts).to_frame()
    t = est["time_s"].to_numpy()
    ok = est["airborne"].to_numpy() & (t > CONVERGED_S)
    true_v = np.interp(t, run.truth.index, run.truth["airspeed_m_s"])
    return float(100.0 * np.nanmean(est["airspeed_m_s"].to_numpy()[ok] / true_v[ok] - 1.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=3, help="campaign flights (default 3)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS),
                    metavar="NAME", help="which (default: all; see the module doc)")
    a = ap.parse_args()
    specs = campaign_flights(a.flights)
    print(f"mean airspeed error (%), flights {', '.join(f'{s.name} {s.aircraft}' for s in specs)}")
    for name in a.variants:
        sensors, options = VARIANTS[name]
        errs = [airspeed_error_pct(s, sensors, options) for s in specs]
        print(f"  {name:<15} " + "  ".join(f"{e:+.2f}" for e in errs), flush=True)


if __name__ == "__main__":
    main()
