"""Gates and run-length logic: which time-base samples are airborne, glide, cruise or turn.

Every gate is a comparison of a signal, or of a centred rolling statistic over ``window_s``,
with a :class:`~estimation.phases.options.SegmentOptions` threshold:

* airborne: ``airspeed >= airborne_airspeed_m_s`` or ``ground speed >=
  airborne_ground_speed_m_s`` (ArduPlane's ``is_flying``), stretches closer than
  ``airborne_merge_s`` merged, shorter than ``airborne_min_duration_s`` dropped, and (where an
  altitude exists) rising ``airborne_min_height_m`` above the ground level;
* speed steady: ``std(V) <= airspeed_std_max_m_s`` and ``|dV/dt| <= airspeed_rate_max_m_s2``
  (least-squares slope ``cov(t, V) / var(t)`` over the window), mean ``V`` inside
  ``[airspeed_min_m_s, airspeed_max_m_s]``;
* wings level: ``|roll| <= bank_limit_rad`` and ``|mean turn rate| < turn_rate_min_rad_s``;
* glide: airborne, motor idle (``throttle <= idle_throttle`` or ``current_a <=
  idle_current_a``), wings level, speed steady;
* cruise: airborne, motor on and steady, wings level, speed steady, ``|mean climb rate| <=
  cruise_climb_rate_max_m_s``;
* turn: airborne, ``|mean turn rate| >= turn_rate_min_rad_s``.

The three kinds exclude each other (idle vs powered, turn rate below vs above its threshold).
A kind's runs separated by at most ``max_dropout_s`` of nothing are joined (turns only with
turns the same way, so an S-turn is two phases), and runs shorter than ``min_duration_s``
are dropped.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from estimation.phases.options import SegmentOptions
from estimation.phases.signals import Signals
from models.types import Array

KINDS = ("glide", "cruise", "turn")
CODE_NAMES = ("", "glide", "cruise", "turn", "turn")
"""Kind of each label code: 0 none, 1 glide, 2 cruise, 3 turn right, 4 turn left."""

Mask = NDArray[np.bool_]


def runs(mask: Mask) -> list[tuple[int, int]]:
    """``(start, stop)`` index pairs (stop exclusive) of the True stretches of ``mask``."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(),
                    strict=True))


def _join_and_prune(mask: Mask, max_hole: int, min_len: int, holes_ok: Mask | None = None
                    ) -> Mask:
    """Join runs of ``mask`` separated by at most ``max_hole`` samples (where ``holes_ok``
    allows, default everywhere), then drop runs shorter than ``min_len``."""
    out = mask.copy()
    spans = runs(mask)
    for (_, stop), (start, _) in zip(spans[:-1], spans[1:], strict=True):
        if start - stop <= max_hole and (holes_ok is None or holes_ok[stop:start].all()):
            out[stop:start] = True
    for start, stop in runs(out):
        if stop - start < min_len:
            out[start:stop] = False
    return out


class Gates:
    """Rolling statistics of ``signals`` over the centred window (NaN-aware)."""

    def __init__(self, signals: Signals, options: SegmentOptions) -> None:
        self.s = signals
        self.o = options
        self.n = max(3, int(round(options.window_s / signals.dt_s)))
        self.min_periods = max(3, int(0.75 * self.n))

    def roll(self, x: Array) -> pd.core.window.rolling.Rolling:
        return pd.Series(x).rolling(self.n, center=True, min_periods=self.min_periods)

    def mean(self, x: Array) -> Array:
        return self.roll(x).mean().to_numpy()

    def std(self, x: Array) -> Array:
        return self.roll(x).std().to_numpy()

    def slope(self, x: Array) -> Array:
        """Least-squares slope ``dx/dt`` over the window: ``cov(t, x) / var(t)``."""
        t = np.arange(x.size) * self.s.dt_s
        t = np.asarray(np.where(np.isfinite(x), t - t[x.size // 2], np.nan), dtype=np.float64)
        mt, mx = self.mean(t), self.mean(x)
        return (self.mean(t * x) - mt * mx) / (self.mean(t * t) - mt * mt)


def airborne_mask(signals: Signals, options: SegmentOptions) -> tuple[Mask, float | None]:
    """Airborne samples and the ground level (m) used for the height check (None if none)."""
    g = signals.grid
    dt = signals.dt_s
    with np.errstate(invalid="ignore"):
        moving = ((g["airspeed_m_s"].to_numpy() >= options.airborne_airspeed_m_s)
                  | (g["ground_speed_m_s"].to_numpy() >= options.airborne_ground_speed_m_s))
    mask = _join_and_prune(moving, int(round(options.airborne_merge_s / dt)),
                           int(round(options.airborne_min_duration_s / dt)))
    alt = g["altitude_m"].to_numpy()
    ground_samples = alt[~moving & np.isfinite(alt)]
    if ground_samples.size == 0:
        return mask, None
    ground = float(np.median(ground_samples))
    for start, stop in runs(mask):
        height = alt[start:stop] - ground
        if np.isfinite(height).any() and np.nanmax(height) < options.airborne_min_height_m:
            mask[start:stop] = False
    return mask, ground


def _speed(signals: Signals, notes: list[str]) -> tuple[Array | None, bool]:
    """The speed the steadiness gates judge and whether it is an airspeed."""
    g = signals.grid
    if signals.has("airspeed_m_s"):
        return g["airspeed_m_s"].to_numpy(), True
    if signals.has("ground_speed_m_s"):
        notes.append("speed steadiness: no airspeed_m_s, used the GPS ground speed (wind not "
                     "removed; no airspeed gate)")
        return g["ground_speed_m_s"].to_numpy(), False
    return None, False


def _steady(gates: Gates, speed: Array | None, real_airspeed: bool, n: int,
            o: SegmentOptions) -> Mask:
    """Steady speed: small spread and slope over the window, an airspeed within range."""
    steady = np.zeros(n, dtype=bool)
    if speed is not None:
        v_mean = gates.mean(speed)
        steady = ((gates.std(speed) <= o.airspeed_std_max_m_s)
                  & (np.abs(gates.slope(speed)) <= o.airspeed_rate_max_m_s2))
        if real_airspeed:
            steady &= (v_mean >= o.airspeed_min_m_s) & (v_mean <= o.airspeed_max_m_s)
    return steady


def _level(signals: Signals, turn_rate: Array, o: SegmentOptions, notes: list[str]) -> Mask:
    """Wings level: small bank and no turn rate (nowhere when neither is known)."""
    g = signals.grid
    level = np.ones(len(g), dtype=bool)
    if signals.has("bank_rad"):
        level &= np.abs(g["bank_rad"].to_numpy()) <= o.bank_limit_rad
    if signals.has("turn_rate_rad_s"):
        level &= np.abs(turn_rate) < o.turn_rate_min_rad_s
    if not signals.has("bank_rad") and not signals.has("turn_rate_rad_s"):
        level[:] = False
    elif not signals.has("bank_rad"):
        notes.append("wings level: no roll, judged from the turn rate alone")
    return level


def _power(signals: Signals, o: SegmentOptions, notes: list[str]
           ) -> tuple[Array | None, float, float]:
    """The motor signal (throttle, else current), its idle level and steadiness bound."""
    g = signals.grid
    if signals.has("throttle"):
        return g["throttle"].to_numpy(), o.idle_throttle, o.throttle_std_max
    if signals.has("current_a"):
        notes.append("motor state: no throttle, used current_a "
                     f"(idle at <= {o.idle_current_a:g} A)")
        return g["current_a"].to_numpy(), o.idle_current_a, o.current_std_max_a
    return None, math.nan, math.nan


def _unavailable(signals: Signals, no_speed: bool, no_power: bool,
                 notes: list[str]) -> dict[str, str]:
    """The kinds that cannot be detected, with the reason."""
    unavailable: dict[str, str] = {}
    if no_speed:  # segment() refuses such a log; kept for direct callers
        unavailable["glide"] = unavailable["cruise"] = "needs airspeed_m_s (or vn and ve)"
    if no_power:
        unavailable["glide"] = "needs throttle or current_a to tell that the motor is idle"
        notes.append("cruise: no throttle or current_a, throttle steadiness not checked")
    if not signals.has("bank_rad") and not signals.has("turn_rate_rad_s"):
        reason = "needs roll, or yaw / gyro_y, gyro_z, pitch / vn, ve for the turn rate"
        unavailable.setdefault("glide", reason)
        unavailable.setdefault("cruise", reason)
    if not signals.has("climb_rate_m_s"):
        unavailable.setdefault("cruise", "needs vd, baro_alt_m or alt_m for the climb rate")
    if not signals.has("turn_rate_rad_s"):
        unavailable["turn"] = "needs yaw, gyro_y/gyro_z/roll/pitch, or vn/ve for the turn rate"
    return unavailable


def labels(signals: Signals, airborne: Mask, options: SegmentOptions
           ) -> tuple[NDArray[np.int8], dict[str, str], list[str]]:
    """Per-sample label codes (see ``CODE_NAMES``), the kinds that cannot be
    detected with the reason, and notes on degraded gates."""
    g, o = signals.grid, options
    gates = Gates(signals, options)
    notes: list[str] = []
    cols = list(signals.columns) or ["no finite column"]

    speed, real_airspeed = _speed(signals, notes)
    turn_rate = gates.mean(g["turn_rate_rad_s"].to_numpy())
    with np.errstate(invalid="ignore"):
        steady = _steady(gates, speed, real_airspeed, len(g), o)
        level = _level(signals, turn_rate, o, notes)
        power, idle_at, power_std = _power(signals, o, notes)
        climb = gates.mean(g["climb_rate_m_s"].to_numpy())
        glide = airborne & level & steady
        cruise = airborne & level & steady & (np.abs(climb) <= o.cruise_climb_rate_max_m_s)
        if power is not None:
            glide &= power <= idle_at
            cruise &= (power > idle_at) & (gates.std(power) <= power_std)
        right = airborne & (turn_rate >= o.turn_rate_min_rad_s)
        left = airborne & (turn_rate <= -o.turn_rate_min_rad_s)
        turn = right | left

    unavailable = _unavailable(signals, speed is None, power is None, notes)
    for kind, reason in unavailable.items():
        notes.append(f"{kind}: not detected: {reason} (the log has: {', '.join(cols)})")

    code = np.zeros(len(g), dtype=np.int8)
    max_hole = int(round(o.max_dropout_s / signals.dt_s))
    min_len = int(round(o.min_duration_s / signals.dt_s))
    free = ~glide & ~cruise & ~turn
    for k, kind, mask in ((1, "glide", glide), (2, "cruise", cruise), (3, "turn", right),
                          (4, "turn", left)):
        if kind not in unavailable:
            code[_join_and_prune(mask & (code == 0), max_hole, min_len, free)] = k
    return code, unavailable, notes
