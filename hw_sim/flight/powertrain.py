"""The glider's electric powertrain in flight: battery -> ESC -> motor -> folding propeller.

The shaft speed is the quasi-steady torque balance of the motor and the propeller at each
step (the mechanical time constant J R / Kt^2 of this drive is about 40 ms, short compared with
the ESC slew and the flight dynamics)::

    Q_motor(d, omega) = Q_prop(rho, n, V_axial),      n = omega / (2 pi)

with ``Q_motor`` from :func:`models.drivetrain.electrical_state` (Drela's first-order motor,
averaged ESC, Thevenin battery) and ``Q_prop = CP(J) rho n^2 D^5 / (2 pi)``
(:meth:`models.propeller.Propeller.torque_nm`); then ``T = CT(J) rho n^2 D^4``. The balance is
unique where Q_motor falls and Q_prop rises with omega, which holds above the speed at which J
reaches the propeller's clamp j_max (below it the torque of a windmilling propeller falls with
speed, and there may be three zeros: :func:`balance` takes the first, from below, of the window
it searches). It is solved on a fine grid around the previous step's speed (see
:func:`balance`).

Below ``fold_below_duty`` the motor is stopped and the folding propeller lies back along the
nacelle: zero rpm, zero thrust (the folded blades' drag is part of the airframe CD0).

Battery: ``V_oc = N_cells (v_full - (v_full - v_empty) Q_used / C)``, a linear discharge
curve (a simplification of the flat LiPo curve), with internal resistance R_int; the ESC
efficiency and quiescent current come from :class:`models.esc.Esc`.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass, field
from functools import lru_cache
from typing import overload

import numpy as np
from scipy.optimize import brentq

from models.drivetrain import electrical_state
from models.esc import Esc
from models.motor import DCMotor
from models.propeller import APCE_10X7, APCE_10X7_DIAMETER_M, Propeller, PropellerCoefficients
from models.supply import Supply

TWO_PI = 2.0 * math.pi
WINDOW_RAD_S = 16.0
WINDOW_POINTS = 257
_WINDOW = np.linspace(-WINDOW_RAD_S, WINDOW_RAD_S, WINDOW_POINTS)
_WINDOW_OFFSETS = tuple(_WINDOW.tolist())
_CENTRE = WINDOW_POINTS // 2  # _WINDOW[_CENTRE] == 0.0: the previous step's speed

# A 2836-size ~900 rpm/V outrunner on 3S swinging a 10x7 folding prop: the usual power set of
# 1.5 kg electric motor gliders (~150-200 W at full throttle, 30-60 W electrical in cruise).
# R and I0 are typical catalogue values for this size; inertia as models.motor.DEFAULT_MOTOR.
GLIDER_MOTOR = DCMotor(kv_rpm_per_v=900.0, r_ohm=0.08, i0_a=0.5, inertia_kg_m2=6.0e-5)


@dataclass(frozen=True)
class Battery:
    """LiPo pack: linear open-circuit voltage vs charge used, and an internal resistance."""

    cells: int = 3
    v_full_per_cell: float = 4.15
    v_empty_per_cell: float = 3.55
    capacity_ah: float = 2.2
    internal_resistance_ohm: float = 0.035

    def __post_init__(self) -> None:
        if self.cells < 1:
            raise ValueError(f"cells must be >= 1, got {self.cells!r}")
        if not 0 < self.v_empty_per_cell < self.v_full_per_cell:
            raise ValueError("need 0 < v_empty_per_cell < v_full_per_cell")
        if not self.capacity_ah > 0 or not self.internal_resistance_ohm >= 0:
            raise ValueError("capacity_ah must be > 0 and internal_resistance_ohm >= 0")

    def open_circuit_v(self, used_ah: float) -> float:
        """``V_oc = N (v_full - (v_full - v_empty) min(Q_used / C, 1))`` in V."""
        frac = min(max(used_ah / self.capacity_ah, 0.0), 1.0)
        return self.cells * (self.v_full_per_cell
                             - (self.v_full_per_cell - self.v_empty_per_cell) * frac)

    def supply(self, used_ah: float) -> Supply:
        """The pack as a :class:`models.supply.Supply` after ``used_ah`` of discharge."""
        return Supply(self.open_circuit_v(used_ah), self.internal_resistance_ohm)


@dataclass(frozen=True)
class Powertrain:
    """Propeller, motor, ESC and battery of the aircraft."""

    propeller: Propeller = field(
        default_factory=lambda: Propeller(APCE_10X7_DIAMETER_M, APCE_10X7))
    motor: DCMotor = GLIDER_MOTOR
    esc: Esc = field(default_factory=Esc)
    battery: Battery = field(default_factory=Battery)
    fold_below_duty: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 <= self.fold_below_duty < 1.0:
            raise ValueError(f"fold_below_duty must be in [0, 1), got {self.fold_below_duty!r}")


@dataclass(frozen=True, slots=True)
class PropulsionPoint:
    """The balanced powertrain at one instant (SI)."""

    omega_rad_s: float
    thrust_n: float
    prop_torque_nm: float
    bus_voltage_v: float
    bus_current_a: float
    motor_current_a: float
    advance_ratio: float
    folded: bool

    @property
    def rpm(self) -> float:
        return self.omega_rad_s * 60.0 / TWO_PI


@overload
def _residual(omega: float, duty: float, v_axial: float, rho: float,
              pt: Powertrain, supply: Supply) -> float: ...


@overload
def _residual(omega: np.ndarray, duty: float, v_axial: float, rho: float,
              pt: Powertrain, supply: Supply) -> np.ndarray: ...


def _residual(omega: float | np.ndarray, duty: float, v_axial: float, rho: float,
              pt: Powertrain, supply: Supply) -> float | np.ndarray:
    """``Q_motor - Q_prop`` in N m at the shaft speed(s) ``omega``: a float for a float (the
    models' scalar paths), an array for an array (one vectorised call)."""
    q_m = electrical_state(duty, omega, pt.motor, pt.esc, supply).motor_torque_nm
    q_p = pt.propeller.torque_nm(rho, omega / TWO_PI, v_axial)
    if type(q_m) is float and type(q_p) is float:
        return q_m - q_p
    return np.asarray(q_m) - np.asarray(q_p)


def _interp_cell(g_lo: float, g_hi: float, r_lo: float, r_hi: float) -> float:
    """Zero of the line through ``(g_lo, r_lo)`` and ``(g_hi, r_hi)``, ``r_lo > 0 >= r_hi``
    (linear inverse interpolation, :func:`numpy.interp` on the reversed cell)."""
    return float(np.interp(0.0, (r_hi, r_lo), (g_hi, g_lo)))


def _root_on_grid(grid: np.ndarray, residual: np.ndarray) -> tuple[float, float, float] | None:
    """First sign change (+ to -) of ``residual``: (root by linear inverse interpolation,
    cell start, cell end), or None."""
    neg = np.flatnonzero(residual <= 0.0)
    if neg.size == 0 or neg[0] == 0:
        return None
    i = int(neg[0])
    root = _interp_cell(float(grid[i - 1]), float(grid[i]), float(residual[i - 1]),
                        float(residual[i]))
    return root, float(grid[i - 1]), float(grid[i])


@lru_cache(maxsize=64)
def _torque_rises_with_speed(c: PropellerCoefficients) -> tuple[bool, bool]:
    """Whether ``CP(J) n^2`` increases with n (a) wherever ``0 <= J <= j_max`` and (b) where J
    is clamped at j_max.

    (a): with ``J = V / (n D)``, ``d/dn [CP(J) n^2] = n (2 CP(J) - J CP'(J))``, so the
    condition is ``p(J) = sum_k (2 - k) cp_k J^k > 0`` on ``[0, j_max]``, checked at both
    ends and at the zeros of ``p'`` (their real parts, clipped into the interval: a superset
    of the interior extrema); ``p(0) = 2 CP(0) > 0`` also covers J clamped to 0 (V <= 0).
    (b): ``CP(j_max) >= 0``.
    """
    p = np.polynomial.Polynomial([(2 - k) * ck for k, ck in enumerate(c.cp)])
    crit = np.clip(p.deriv().roots().real, 0.0, c.j_max)
    at = np.concatenate(([0.0, c.j_max], crit))
    return bool(np.all(p(at) > 0.0)), bool(c.cp_of(c.j_max) >= 0.0)


def _residual_falls(pt: Powertrain, v_axial: float, omega_lo: float) -> bool:
    """Whether ``Q_motor - Q_prop`` is known to be non-increasing for ``omega >= omega_lo``
    (> 0), so that its sign changes once at most there.

    Q_motor always falls with omega > 0: ``I_m = (d (V_oc - R_s I_q) - omega / Kv) /
    (R_m + k d^2 R_s)`` rises with its numerator on both branches of k and is 0 where they
    meet, ``max(I_m, 0)`` (non-regenerative ESC) keeps that, and ``Q = Kt (I_m - I0)``.
    Q_prop rises where (a) of :func:`_torque_rises_with_speed` holds, except, for V > 0,
    below the speed ``2 pi V / (j_max D)`` at which J reaches the clamp j_max: there
    ``Q = CP(j_max) rho n^2 D^5 / (2 pi)`` falls with n when ``CP(j_max) < 0`` (windmilling),
    so ``omega_lo`` must then lie above that speed.
    """
    prop = pt.propeller
    c = prop.coefficients
    unclamped, clamped = _torque_rises_with_speed(c)
    if not unclamped:
        return False
    return (clamped or v_axial <= 0.0
            or omega_lo > TWO_PI * v_axial / (c.j_max * prop.diameter_m))


def _root_in_window(guess: float, args: tuple) -> tuple[float, float, float] | None:
    """:func:`_root_on_grid` on the window ``guess + _WINDOW``.

    Where the residual falls (:func:`_residual_falls`) the first index with ``r <= 0`` is
    found by bisection of the grid index with scalar residuals, which gives the same cell;
    the speed moves by ~0.03 rad/s (a quarter of a cell) per step, so the cells on either
    side of ``guess`` are tried first. Elsewhere the whole window is tabulated.
    """
    _, v_axial, _, pt, _ = args
    if not _residual_falls(pt, v_axial, guess + _WINDOW_OFFSETS[0]):
        grid = guess + _WINDOW
        return _root_on_grid(grid, _residual(grid, *args))

    values: dict[int, float] = {}

    def r(i: int) -> float:
        if i not in values:
            values[i] = _residual(guess + _WINDOW_OFFSETS[i], *args)
        return values[i]

    def nonpositive(i: int) -> bool:
        return r(i) <= 0.0

    # [lo, hi]: where the first index with r <= 0 lies (WINDOW_POINTS: nowhere)
    if nonpositive(_CENTRE):
        lo, hi = (0, _CENTRE - 1) if nonpositive(_CENTRE - 1) else (_CENTRE, _CENTRE)
    elif nonpositive(_CENTRE + 1):
        lo, hi = _CENTRE + 1, _CENTRE + 1
    else:
        lo, hi = _CENTRE + 2, WINDOW_POINTS
    i = bisect_left(range(WINDOW_POINTS), True, lo, hi, key=nonpositive)
    if i == 0 or i == WINDOW_POINTS:
        return None
    g_lo, g_hi = guess + _WINDOW_OFFSETS[i - 1], guess + _WINDOW_OFFSETS[i]
    return _interp_cell(g_lo, g_hi, r(i - 1), r(i)), g_lo, g_hi


def balance(pt: Powertrain, duty: float, v_axial_m_s: float, rho_kg_m3: float,
            used_ah: float = 0.0, omega_guess: float | None = None) -> PropulsionPoint:
    """Solve the motor/propeller torque balance and return the operating point.

    The residual ``Q_motor - Q_prop`` is taken on ``WINDOW_POINTS`` speeds within
    +-``WINDOW_RAD_S`` of ``omega_guess``, and the zero of its first sign change (+ to -)
    found by linear inverse interpolation (:func:`numpy.interp`) in that cell: with
    0.125 rad/s spacing and a residual whose curvature scale is ~omega, the speed is exact
    to ~1e-5 rad/s. Where the residual is known to fall over the window (with the default
    propeller: where the window lies above the speed at which J reaches j_max) the cell is
    found by bisection with two or a few more scalar evaluations, elsewhere on the whole
    window in one vectorised call: the same cell and the same speed, to the bit, either way
    (:func:`_root_in_window`). Without a guess, or when the zero
    lies outside the window, a grid over [1 rad/s, 1.5 x no-load speed] brackets it first.
    Thrust and the electrical state are then evaluated at that speed.

    Parameters
    ----------
    pt : Powertrain
    duty : float
        ESC duty in [0, 1].
    v_axial_m_s : float
        Axial inflow at the propeller (body-x air velocity), m/s.
    rho_kg_m3 : float
        Air density.
    used_ah : float
        Charge already taken from the battery, A h.
    omega_guess : float, optional
        The previous step's speed; None starts from the wide grid.

    Returns
    -------
    PropulsionPoint
    """
    supply = pt.battery.supply(used_ah)
    if duty < pt.fold_below_duty:
        es = electrical_state(0.0, 0.0, pt.motor, pt.esc, supply)
        return PropulsionPoint(0.0, 0.0, 0.0, float(es.bus_voltage_v), float(es.bus_current_a),
                               0.0, math.inf, True)
    args = (duty, v_axial_m_s, rho_kg_m3, pt, supply)
    found = None
    if omega_guess is not None and omega_guess > WINDOW_RAD_S + 1.0:
        found = _root_in_window(float(omega_guess), args)
    if found is None:
        w_hi = 1.5 * pt.motor.kv_rad_s_per_v * supply.open_circuit_v + 10.0
        coarse = np.linspace(1.0, w_hi, 2049)
        rough = _root_on_grid(coarse, _residual(coarse, *args))
        if rough is None:
            raise ValueError(f"no motor/propeller balance at duty {duty}, V {v_axial_m_s} m/s")
        grid = max(rough[0], WINDOW_RAD_S + 1.0) + _WINDOW
        found = _root_on_grid(grid, _residual(grid, *args)) or rough
    omega, lo, hi = found
    # the residual has kinks where the non-regenerative ESC stops the motor current
    # (d V_oc' = omega / Kv) and where J reaches the propeller's clamp j_max; in a cell that
    # holds one, linear interpolation is not exact, so Brent's method finishes the job
    kinks = (pt.motor.kv_rad_s_per_v * duty
             * (supply.open_circuit_v - supply.internal_resistance_ohm
                * pt.esc.quiescent_current_a),
             TWO_PI * v_axial_m_s / (pt.propeller.coefficients.j_max * pt.propeller.diameter_m))
    if any(lo <= kink <= hi for kink in kinks):
        omega = float(brentq(_residual, lo, hi, args=args, xtol=1e-10))
    n = omega / TWO_PI
    es = electrical_state(duty, omega, pt.motor, pt.esc, supply)
    return PropulsionPoint(
        omega_rad_s=omega,
        thrust_n=float(pt.propeller.thrust_n(rho_kg_m3, n, v_axial_m_s)),
        prop_torque_nm=float(es.motor_torque_nm),
        bus_voltage_v=float(es.bus_voltage_v),
        bus_current_a=float(es.bus_current_a),
        motor_current_a=float(es.motor_current_a),
        advance_ratio=v_axial_m_s / (n * pt.propeller.diameter_m),
        folded=False,
    )
