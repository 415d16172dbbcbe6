"""``estimate(log, smooth=False, aoa=False, **options)``: the wind along a flight log."""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.stats import chi2

from estimation.filters import SquareRootUKF, gate_thresholds, merwe_weights, run
from estimation.filters import smooth as urts_smooth
from estimation.filters.result import COUNT_FIELDS, FilterResult
from estimation.filters.sigma import SigmaWeights
from estimation.wind import model
from estimation.wind.adapt import WalkAdapter
from estimation.wind.diagnostics import InnovationRecorder
from estimation.wind.floor import TurbulenceFloor, air_velocity_ned, measure, measured_noise
from estimation.wind.inputs import Prepared, prepare
from estimation.wind.options import WindOptions
from estimation.wind.result import WindEstimate

NO_NUMBA_ENV = "BENCHCTL_NO_NUMBA"
"""Set to 1 to make ``engine="auto"`` use the numpy implementation."""


@dataclass(frozen=True, eq=False)
class WindSetup:
    """The numbers both engines use: weights, noise, gates."""

    n: int
    weights: SigmaWeights
    r: NDArray[np.float64]
    params: model.WindParams
    thresholds: NDArray[np.float64]
    groups: NDArray[np.int64]
    gain: float
    options: WindOptions

    @property
    def layout(self) -> model.Layout:
        """The state's layout (the indices of the gain, heading offset and bias states)."""
        return self.params.layout


def setup(options: WindOptions) -> WindSetup:
    """The filter's configuration for ``options`` (see :mod:`estimation.wind.model`)."""
    o = options
    lay = model.layout(bool(o.estimate_scale), o.estimate_bias, bool(o.estimate_heading))
    avg = math.sqrt(o.air_data_rows)  # the pitot's and the vane's means of n white samples
    r = np.diag(np.array([o.gps_vel_std_h_m_s, o.gps_vel_std_h_m_s, o.gps_vel_std_v_m_s,
                          o.airspeed_std_m_s / avg, o.aoa_std_rad / avg,
                          o.sideslip_std_rad]) ** 2)
    noise = model.ProcessNoise(
        accel_std=float(o.accel_std_m_s2_sqrt_s), gain_walk=float(o.scale_walk_per_sqrt_s),
        heading_walk=float(o.heading_walk_rad_sqrt_s),
        bias_walk=float(o.accel_bias_walk_m_s2_sqrt_s), max_step_s=float(o.max_step_s),
        gap_std=float(o.gap_std_m_s), tau_d_s=float(o.wind_d_tau_s or 0.0))
    walk = model.WalkAdaptation(
        window_s=float(o.wind_walk_window_s) if o.adapt_wind_walk else 0.0,
        lo=float(o.wind_walk_min_m_s_sqrt_s), hi=float(o.wind_walk_max_m_s_sqrt_s),
        rate=float(o.wind_walk_rate_per_s), walk_h=float(o.wind_walk_h_m_s_sqrt_s),
        walk_d=float(o.wind_walk_d_m_s_sqrt_s))
    gain = 1.0 / float(o.airspeed_scale)
    params = model.WindParams(layout=lay, noise=noise, walk=walk, gain=gain,
                              reset_speed=float(o.reset_speed_m_s))
    return WindSetup(n=lay.n, weights=merwe_weights(lay.n, o.alpha, o.beta, o.kappa), r=r,
                     params=params, thresholds=gate_thresholds(o.gate_prob, 6),
                     groups=np.asarray(model.GROUPS, dtype=np.int64), gain=gain, options=o)


class _Observers:
    """The numpy filter's ``adapt`` hook: the innovation recorder, then the walk adaptation
    (when on)."""

    def __init__(self, *hooks: Any) -> None:
        self.hooks = [h for h in hooks if h is not None]

    def __call__(self, *args: Any) -> None:
        for hook in self.hooks:
            hook(*args)


def numpy_model(cfg: WindSetup, t: NDArray[np.float64] | None = None,
                z: NDArray[np.float64] | None = None
                ) -> tuple[SquareRootUKF, InnovationRecorder | None]:
    """The wind model as a generic :class:`~estimation.filters.SquareRootUKF` (numpy); with
    the times ``t`` and measurements ``z`` of the record to filter, its ``adapt`` hook
    records the standardised innovations (the recorder is returned) and, with
    ``adapt_wind_walk``, adapts the walk (:mod:`estimation.wind.adapt`)."""
    o = cfg.options
    hx = partial(model.hx, gain=cfg.gain, ic=cfg.layout.gain, ih=cfg.layout.heading)
    walk = recorder = None
    if t is not None and z is not None:
        recorder = InnovationRecorder(hx, cfg.weights, np.diag(cfg.r), z, o.mean_state)
        if o.adapt_wind_walk:
            walk = WalkAdapter(t, recorder.out,
                               (o.wind_walk_h_m_s_sqrt_s, o.wind_walk_d_m_s_sqrt_s),
                               o.wind_walk_window_s, o.wind_walk_min_m_s_sqrt_s,
                               o.wind_walk_max_m_s_sqrt_s, o.wind_walk_rate_per_s)
    adapt = _Observers(recorder, walk) if recorder is not None else None
    return SquareRootUKF(
        fx=partial(model.fx, tau=cfg.params.noise.tau_d_s, ib=cfg.layout.bias),
        hx=hx,
        sqrt_q=partial(_sqrt_q, params=cfg.params), r=cfg.r, weights=cfg.weights,
        mean_state=o.mean_state, groups=model.GROUPS, group_names=model.GROUP_NAMES,
        gate_prob=o.gate_prob, gate_mode=o.gate_mode, gate_reset_s=o.gate_reset_s,
        reset=partial(model.reset_matrix, ic=cfg.layout.gain, min_speed=o.min_airspeed_m_s,
                      ih=cfg.layout.heading)
        if o.polar_reset else None, adapt=adapt), recorder


def _sqrt_q(u: NDArray[np.float64], dt: float, params: model.WindParams
            ) -> NDArray[np.float64]:
    return model.sqrt_q(u, dt, params)


def resolve_engine(engine: str) -> str:
    """``"numba"`` or ``"numpy"`` for an ``engine`` option."""
    from estimation.filters.kernels import HAVE_NUMBA

    if engine == "numba" and not HAVE_NUMBA:
        raise ValueError("wind option engine='numba': numba cannot be imported")
    if engine == "auto":
        off = os.environ.get(NO_NUMBA_ENV, "").strip() not in ("", "0")
        return "numba" if HAVE_NUMBA and not off else "numpy"
    return engine


def run_filter(cfg: WindSetup, prep: Prepared, engine: str) -> FilterResult:
    """Filter the prepared record from ``prep.start`` on with ``engine`` (``"numba"`` or
    ``"numpy"``); the result covers the rows ``prep.start:``. With ``adapt_wind_walk`` the
    filter writes the walks it used into the walk columns of ``prep.u`` (which
    :func:`run_smoother` then uses)."""
    o = cfg.options
    k0 = prep.start
    t, u, z = prep.t[k0:], prep.u[k0:], prep.z[k0:]
    if engine == "numpy":
        ukf, recorder = numpy_model(cfg, t, z)
        result = run(ukf, t, u, z, prep.x0, prep.s0)
        return dataclasses.replace(result, innovations=recorder.out if recorder else None)
    from estimation.filters.kernels import Gates
    from estimation.filters.sqrtlin import tria
    from estimation.wind.kernel import FilterRecord, filter_loop

    big, n, ng = t.size, cfg.n, len(model.GROUP_NAMES)
    out = FilterRecord(x=np.empty((big, n)), s=np.empty((big, n, n)), nis=np.empty((big, ng)),
                       innovations=np.full(z.shape, np.nan),
                       counts=np.zeros((ng, len(COUNT_FIELDS)), dtype=np.int64))
    gates = Gates(groups=cfg.groups, thr=cfg.thresholds, inflate=o.gate_mode == "inflate",
                  reset_s=float(o.gate_reset_s))
    repairs = filter_loop(t, u, z, prep.x0.copy(), tria(prep.s0), cfg.r, _unscented(cfg),
                          gates, cfg.params, out)
    return FilterResult(t=t, x=out.x, s=out.s, nis=out.nis, counts=out.counts,
                        group_names=model.GROUP_NAMES, repairs=int(repairs),
                        innovations=out.innovations)


def _unscented(cfg: WindSetup) -> Any:
    """The compiled loops' :class:`~estimation.filters.kernels.Unscented` of ``cfg``."""
    from estimation.filters.kernels import Unscented

    w = cfg.weights
    return Unscented(wm=w.wm, wc=w.wc, gamma=float(w.gamma),
                     mean_state=bool(cfg.options.mean_state))


def run_smoother(cfg: WindSetup, prep: Prepared, filtered: FilterResult,
                 engine: str) -> FilterResult:
    """Smooth a filtered record (of the rows ``prep.start:``) with ``engine``."""
    u = prep.u[prep.start:]
    if engine == "numpy":
        sm = urts_smooth(numpy_model(cfg)[0], filtered, u)
        return dataclasses.replace(sm, innovations=filtered.innovations)
    from estimation.wind.kernel import smooth_loop

    x = np.empty_like(filtered.x)
    s = np.empty_like(filtered.s)
    repairs = smooth_loop(filtered.t, u, filtered.x, filtered.s, _unscented(cfg), cfg.params,
                          x, s)
    return FilterResult(t=filtered.t, x=x, s=s, nis=filtered.nis, counts=filtered.counts,
                        group_names=filtered.group_names,
                        repairs=filtered.repairs + int(repairs), smoothed=True,
                        innovations=filtered.innovations)


GPS_DOF = 3
ADAPT_DONE_RATIO = 1.25


GPS_NIS_MEDIAN = float(chi2.median(GPS_DOF))


def gps_nis_ratio(filtered: FilterResult) -> float:
    """Median GPS NIS over the median of chi-square(3) (2.366): 1 for a consistent filter,
    and unmoved by the spikes the gate inflates (NaN without a GPS update)."""
    nis = filtered.nis[:, model.GROUP_NAMES.index("gps")]
    ok = np.isfinite(nis)
    return float(np.median(nis[ok]) / GPS_NIS_MEDIAN) if ok.any() else float("nan")


def adapted_filter(opts: WindOptions, prep: Prepared, engine: str
                   ) -> tuple[WindSetup, FilterResult, int]:
    """Run the filter, raising the model-error noises ``accel_std_m_s2_sqrt_s`` and
    ``sideslip_std_rad`` together by covariance matching while the GPS NIS says they are too
    small (:class:`WindOptions`, ``adapt_model_noise``).

    Returns the setup used, its filtered record and the number of filter passes."""
    cfg = setup(opts)
    filtered = run_filter(cfg, prep, engine)
    passes = 1
    if not opts.adapt_model_noise:
        return cfg, filtered, passes
    ratio = gps_nis_ratio(filtered)
    if not ratio > opts.adapt_nis_ratio:
        return cfg, filtered, passes
    while passes <= opts.adapt_iterations and ratio > ADAPT_DONE_RATIO:
        o, f = cfg.options, math.sqrt(ratio)
        cfg = setup(replace(o, accel_std_m_s2_sqrt_s=o.accel_std_m_s2_sqrt_s * f,
                            sideslip_std_rad=o.sideslip_std_rad * f))
        filtered = run_filter(cfg, prep, engine)
        passes += 1
        ratio = gps_nis_ratio(filtered)
    return cfg, filtered, passes


def estimate(log: pd.DataFrame, smooth: bool = False, aoa: bool = False,
             **options: Any) -> WindEstimate:
    """Estimate the wind along a flight log with the square-root UKF (and the RTS smoother).

    Parameters
    ----------
    log : pandas.DataFrame
        Canonical FlightLog with ``gyro_*``, ``accel_*``, ``roll``, ``pitch``, ``yaw``,
        ``vn``, ``ve``, ``vd``, ``airspeed_m_s`` (and ``aoa`` with ``aoa=True``).
    smooth : bool
        Also run the unscented RTS smoother; the estimate is then the smoothed one.
    aoa : bool
        Use the AoA vane (``aoa - aoa_offset_rad``): makes the vertical wind observable.
    **options
        Fields of :class:`~estimation.wind.options.WindOptions` (noise, priors, gates,
        ``gps_latency_s``, ``sideslip``, ``estimate_scale``, ``engine``, ...).

    Returns
    -------
    WindEstimate
        ``to_frame()`` has ``time_s, wind_n, wind_e, wind_d``, their ``_std`` and
        ``airspeed_scale``; ``summary()`` the mean wind, updrafts and counts.

    Raises
    ------
    ValueError
        An unknown or out-of-range option, or (``LogError``) a log that is not a FlightLog
        or lacks a needed column -- one line naming it.
    """
    opts = WindOptions.from_dict(options)
    if opts.polar_reset is None:  # with the vane (WindOptions)
        opts = replace(opts, polar_reset=bool(aoa))
    prep = prepare(log, opts, aoa)
    engine = resolve_engine(opts.engine)
    cfg, filtered, passes = adapted_filter(prep.options, prep, engine)
    if opts.noise_from_log:  # a second pass with the walks and white noise the log shows
        floor = _floor(prep, _states(prep, cfg, filtered))
        prep = prepare(log, measured_noise(prep.options, floor), aoa)
        cfg, filtered, more = adapted_filter(prep.options, prep, engine)
        passes += more
    smoothed = run_smoother(cfg, prep, filtered, engine) if smooth else None
    return _assemble(log, prep, cfg, filtered, smoothed, engine, passes, aoa)


@dataclass(frozen=True, eq=False)
class _States:
    """The filter's (or smoother's) record on the log's rows (NaN before ``prep.start``),
    with the calibration and the air angles it implies."""

    x: NDArray[np.float64]
    scale: NDArray[np.float64]
    scale_std: NDArray[np.float64]
    heading: NDArray[np.float64]
    heading_std: NDArray[np.float64]
    speed: NDArray[np.float64]
    alpha: NDArray[np.float64]
    beta: NDArray[np.float64]


def _states(prep: Prepared, cfg: WindSetup, out: FilterResult) -> _States:
    """:class:`_States` of the record ``out`` of the rows ``prep.start:``."""
    big, k0 = prep.t.size, prep.start
    x = np.full((big, cfg.n), np.nan)
    x[k0:] = out.x
    scale_std = np.full(big, np.nan)
    _, ic, ih, _ = cfg.layout
    std = out.std
    if ic >= 0:  # airspeed_scale = 1 / c, its 1-sigma to first order sigma_c / c^2
        scale = 1.0 / x[:, ic]
        scale_std[k0:] = std[:, ic] * scale[k0:] ** 2
    else:
        scale = np.where(np.arange(big) >= k0, 1.0 / cfg.gain, np.nan)
        scale_std[k0:] = 0.0
    heading = np.where(np.arange(big) >= k0, cfg.options.heading_offset_rad, np.nan)
    heading_std = np.where(np.arange(big) >= k0, 0.0, np.nan)
    if ih >= 0:
        heading = x[:, ih].copy()
        heading_std[k0:] = std[:, ih]
    vb = x[:, 0:3]
    speed = np.linalg.norm(vb, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        beta = np.arcsin(np.clip(vb[:, 1] / speed, -1.0, 1.0))
    return _States(x=x, scale=scale, scale_std=scale_std, heading=heading,
                   heading_std=heading_std, speed=speed, alpha=np.arctan2(vb[:, 2], vb[:, 0]),
                   beta=beta)


def _floor(prep: Prepared, st: _States) -> TurbulenceFloor:
    """The turbulence floor of the log (:func:`estimation.wind.floor.measure`)."""
    return measure(prep.t, prep.u, np.arctan2(prep.u[:, 12], prep.u[:, 9]), prep.gps_velocity,
                   prep.pitot, st.scale, st.alpha, st.beta, st.heading, prep.airborne)


def _assemble(log: pd.DataFrame, prep: Prepared, cfg: WindSetup, filtered: FilterResult,
              smoothed: FilterResult | None, engine: str, passes: int, aoa: bool
              ) -> WindEstimate:
    """The :class:`WindEstimate` on the log's rows from the filter's (and smoother's)
    record of the rows ``prep.start:``."""
    out = smoothed or filtered
    st = _states(prep, cfg, out)
    cov = np.full((prep.t.size, 3, 3), np.nan)
    cov[prep.start:] = np.einsum("kij,klj->kil", out.s[:, 3:6, :], out.s[:, 3:6, :])
    _, ic, ih, ib = cfg.layout
    floor = _floor(prep, st)
    if cfg.options.turbulence_floor:
        air = air_velocity_ned(prep.u, st.speed, st.alpha, st.beta, st.heading)
        _apply_floor(floor, cov, air, st.scale, st.scale_std, st.heading_std, ic >= 0, ih >= 0)
    lat = log["lat_deg"].to_numpy(dtype=np.float64) if "lat_deg" in log.columns else None
    lon = log["lon_deg"].to_numpy(dtype=np.float64) if "lon_deg" in log.columns else None
    if lat is not None:
        lat = pd.Series(lat).interpolate(limit_area="inside").to_numpy()
        lon = pd.Series(lon).interpolate(limit_area="inside").to_numpy()
    x = st.x
    return WindEstimate(
        t=prep.t, wind=x[:, 3:6].copy(), wind_cov=cov, airspeed_scale=st.scale,
        airspeed_scale_std=st.scale_std, airspeed=st.speed, alpha=st.alpha,
        beta=st.beta, imu_bias=x[:, ib:ib + 3].copy() if ib >= 0 else None,
        airborne=prep.airborne, pitot=prep.pitot, gps_velocity=prep.gps_velocity,
        filtered=filtered, smoothed_result=smoothed, options=cfg.options, aoa=aoa,
        engine=engine, filter_passes=passes, lat_deg=lat, lon_deg=lon,
        heading_offset=st.heading, heading_offset_std=st.heading_std,
        observability=prep.observability, wind_walk=prep.u[:, 18:21].copy(),
        turbulence_floor=floor)


def _apply_floor(floor: TurbulenceFloor, cov: NDArray[np.float64], air: NDArray[np.float64],
                 scale: NDArray[np.float64], scale_std: NDArray[np.float64],
                 heading_std: NDArray[np.float64], scale_estimated: bool,
                 heading_estimated: bool) -> None:
    """Add the floor (in place) where the calibration is learned (:mod:`estimation.wind.
    floor`): on the horizontal wind covariance ``sigma_h^2 t t^T`` for an estimated scale and
    ``sigma_h^2 n n^T`` for an estimated heading offset (``t`` the unit horizontal air
    velocity ``air``, ``n`` it turned by +90 deg; both: ``sigma_h^2 I``), and ``sigma_h / V``
    in quadrature on the relative scale sigma and the heading offset's sigma."""
    if floor.wind_std_m_s <= 0 or not (scale_estimated or heading_estimated):
        return
    h = air[:, :2]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = h / np.linalg.norm(h, axis=1)[:, None]
    t = np.where(np.isfinite(t), t, 0.0)
    n = np.column_stack([-t[:, 1], t[:, 0]])
    add = np.zeros((t.shape[0], 2, 2))
    if scale_estimated:
        add += np.einsum("ki,kj->kij", t, t)
    if heading_estimated:
        add += np.einsum("ki,kj->kij", n, n)
    cov[:, :2, :2] += floor.wind_std_m_s ** 2 * add
    rel = floor.relative
    if scale_estimated:
        scale_std[:] = np.hypot(scale_std, scale * rel)
    if heading_estimated:
        heading_std[:] = np.hypot(heading_std, rel)
