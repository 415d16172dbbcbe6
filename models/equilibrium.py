"""Steady rotor speed: the one equilibrium solver of the motor/propeller torque balance.

The rotor is in equilibrium where the motor's shaft torque equals the propeller's,

.. math::

    f(\\omega) = Q_m(\\omega) - Q_p(\\omega) = 0,

and the equilibrium is stable where ``f`` falls through zero (a faster rotor is braked, a
slower one accelerated). For the physical drivetrain of the bench (:func:`drivetrain_balance`,
the component equations of :mod:`models.drivetrain`, :mod:`models.motor`, :mod:`models.esc`,
:mod:`models.supply` and :mod:`models.propeller`)::

    I_m   = (d (V_oc - R_s I_q) - omega / Kv) / (R + k d^2 R_s)    (k = 1/eta or eta)
    Q_m   = Kt (I_m - I0 sign(omega))
    Q_p   = CP(J) rho n^2 D^5 / (2 pi),   n = omega / (2 pi),   J = V / (n D)

A fitted drive (:mod:`models.operating_point`: CT/CP curves of J and rpm, the fitted motor
constants) gives its own ``f``; :func:`solve_balance` takes any vectorised ``f``.

Which root
----------
``f`` can have several stable roots: at low duty in a fast airflow the propeller windmills,
so ``f`` falls through zero near the motor's own low speed, rises again where the windmilling
torque grows, and falls a second time at the windmilling speed. ``f`` is sampled on
``samples`` speeds evenly spaced in ``[lo, hi]`` and the root taken is the highest stable
one (the last sample interval where ``f`` falls through zero): the one reached coming down
from a faster set point, and the conservative one for rpm and negative thrust. Where ``f``
falls monotonically (one root) it is the only one. The bracketing
interval is then refined to the float resolution (:func:`models._roots.refine_falling`,
Illinois regula falsi).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models._roots import refine_falling
from models.drivetrain import ElectricalState, electrical_state
from models.esc import Esc
from models.motor import DCMotor
from models.propeller import Propeller
from models.supply import Supply
from models.types import Array

Balance = Callable[[Array], Array]
TWO_PI = 2.0 * math.pi
#: Speeds sampled in the bracket to find the chosen root's interval.
SAMPLES = 400
#: Grid sizes (samples x points) up to which the whole grid is evaluated in one call.
_GRID_AT_ONCE = 1 << 18


@dataclass(frozen=True)
class BalanceRoot:
    """Root of a torque balance per point (arrays of the bracket's shape).

    Attributes
    ----------
    omega_rad_s : ndarray
        The chosen stable root; NaN where none was found.
    found : ndarray of bool
        False where ``f`` has no stable root in the bracket (by the rule).
    """

    omega_rad_s: Array
    found: NDArray[np.bool_]


def solve_balance(balance: Balance, lo: ArrayLike, hi: ArrayLike, *,
                  samples: int = SAMPLES) -> BalanceRoot:
    """Highest stable root of ``f = balance(omega)`` in ``[lo, hi]`` per point.

    Parameters
    ----------
    balance : callable
        ``f(omega) = Q_m - Q_p`` (N m or any positive multiple, e.g. the shaft acceleration),
        elementwise: given speeds of shape ``(N,)`` (or ``(S, N)``: S speeds per point) it
        returns ``f`` of the same shape for the N points it was built for.
    lo, hi : array_like
        Bracket of each point, rad/s, ``hi > lo`` (shape ``(N,)`` or scalars for N = 1).
    samples : int
        Speeds sampled in each bracket (>= 2). A pair of roots closer than
        ``(hi - lo) / (samples - 1)`` can be missed.

    Returns
    -------
    BalanceRoot
        Arrays of shape ``(N,)``.
    """
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    a0, b0 = np.broadcast_arrays(np.atleast_1d(np.asarray(lo, dtype=np.float64)),
                                 np.atleast_1d(np.asarray(hi, dtype=np.float64)))
    t = np.linspace(0.0, 1.0, samples)
    grid = a0[None, :] + (b0 - a0)[None, :] * t[:, None]
    grid[-1] = b0  # the bracket's ends exactly
    k = _highest_fall(balance, grid)
    found = k >= 0
    cols = np.arange(a0.size)
    kk = np.where(found, k, 0)
    a, b = grid[kk, cols], grid[kk + 1, cols]
    w = refine_falling(balance, a, b)
    return BalanceRoot(omega_rad_s=np.where(found, w, math.nan), found=found)


def _highest_fall(balance: Balance, grid: Array) -> NDArray[np.intp]:
    """Index k of the last sample interval ``[grid[k], grid[k+1]]`` where ``f`` falls
    through zero (-1: none)."""
    s, n = grid.shape
    if s * n <= _GRID_AT_ONCE:
        fv = np.asarray(balance(grid), dtype=np.float64).reshape(s, n)
        falls = (fv[:-1] > 0.0) & (fv[1:] <= 0.0)
        k = s - 2 - np.argmax(falls[::-1], axis=0)
        return np.where(falls.any(axis=0), k, -1).astype(np.intp)
    k = np.full(n, -1, dtype=np.intp)  # row by row: memory O(N) for a flight log's samples
    prev = np.asarray(balance(grid[0]), dtype=np.float64).reshape(n)
    for i in range(1, s):
        cur = np.asarray(balance(grid[i]), dtype=np.float64).reshape(n)
        k = np.where((prev > 0.0) & (cur <= 0.0), i - 1, k)
        prev = cur
    return k


@dataclass(frozen=True)
class RotorEquilibrium:
    """Steady state of the drivetrain at the chosen root (0 rad/s where there is none).

    Attributes
    ----------
    omega_rad_s, rpm : float or ndarray
        Shaft speed.
    found : bool or ndarray of bool
        False where the rotor has no stable root (it is stopped, omega = 0).
    electrical : ElectricalState
        Bus and motor quantities at omega (:func:`models.drivetrain.electrical_state`);
        ``electrical.motor_torque_nm`` is the motor's shaft torque.
    thrust_n, propeller_torque_nm : float or ndarray
        ``CT(J) rho n^2 D^4`` and ``CP(J) rho n^2 D^5 / (2 pi)`` at omega.
    """

    omega_rad_s: float | Array
    rpm: float | Array
    found: bool | NDArray[np.bool_]
    electrical: ElectricalState
    thrust_n: float | Array
    propeller_torque_nm: float | Array


def drivetrain_balance(duty: ArrayLike, airspeed_m_s: ArrayLike, rho_kg_m3: ArrayLike,
                       motor: DCMotor, esc: Esc, supply: Supply, propeller: Propeller
                       ) -> Balance:
    """``f(omega) = Q_m - Q_p`` of the component models (equations: module docstring)."""

    def f(w: Array) -> Array:
        q_m = electrical_state(duty, w, motor, esc, supply).motor_torque_nm
        return np.asarray(q_m - propeller.torque_nm(rho_kg_m3, w / TWO_PI, airspeed_m_s))

    return f


def default_bracket(balance: Balance, duty: Array, airspeed_m_s: Array, motor: DCMotor,
                    supply: Supply, propeller: Propeller) -> tuple[Array, Array]:
    """``[1e-6, top]`` rad/s, ``top = max(Kv d V_oc, 2 pi V / (0.5 D), 1)`` doubled (up to 60
    times) until ``f(top) < 0``: above the motor's free-run speed and the speed at J = 0.5."""
    top = np.maximum(np.maximum(motor.kv_rad_s_per_v * duty * supply.open_circuit_v,
                                TWO_PI * airspeed_m_s / (0.5 * propeller.diameter_m)), 1.0)
    for _ in range(60):
        grow = np.asarray(balance(top)) >= 0.0
        if not grow.any():
            break
        top = np.where(grow, 2.0 * top, top)
    return np.full_like(top, 1e-6), top


def rotor_equilibrium(
    duty: ArrayLike, airspeed_m_s: ArrayLike, rho_kg_m3: ArrayLike, motor: DCMotor, esc: Esc,
    supply: Supply, propeller: Propeller, *,
    bracket: tuple[ArrayLike, ArrayLike] | None = None, samples: int = SAMPLES,
) -> RotorEquilibrium:
    """Steady rotor speed of the drivetrain, ``Q_motor(omega) = Q_prop(omega)``, at the
    highest stable root (module docstring).

    Parameters
    ----------
    duty : array_like
        ESC duty in [0, 1] (``esc.duty_of_pulse(pulse_us)`` for a throttle pulse).
    airspeed_m_s, rho_kg_m3 : array_like
        Axial airspeed at the propeller and air density.
    motor, esc, supply, propeller
        The component models.
    bracket : (lo, hi), optional
        Speeds searched, rad/s; default :func:`default_bracket`.
    samples : int
        Speeds sampled in the bracket.

    Returns
    -------
    RotorEquilibrium
        Floats for scalar inputs, arrays of the broadcast shape otherwise; omega = 0 (the
        rotor stopped) where no stable root exists.
    """
    scalar = all(np.ndim(x) == 0 for x in (duty, airspeed_m_s, rho_kg_m3))
    d, v, rho = (np.atleast_1d(a).ravel() for a in np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in (duty, airspeed_m_s, rho_kg_m3))))
    if scalar:
        f = drivetrain_balance(float(d[0]), float(v[0]), float(rho[0]), motor, esc, supply,
                               propeller)
    else:
        f = drivetrain_balance(d, v, rho, motor, esc, supply, propeller)
    lo, hi = bracket if bracket is not None else default_bracket(f, d, v, motor, supply,
                                                                propeller)
    lo_a, hi_a = (np.broadcast_to(np.asarray(x, dtype=np.float64), d.shape) for x in (lo, hi))
    res = solve_balance(f, lo_a, hi_a, samples=samples)
    w = np.where(res.found, res.omega_rad_s, 0.0)
    if scalar:
        wf, vf, rf, df = float(w[0]), float(v[0]), float(rho[0]), float(d[0])
        nf = wf / TWO_PI
        return RotorEquilibrium(
            omega_rad_s=wf, rpm=60.0 * nf, found=bool(res.found[0]),
            electrical=electrical_state(df, wf, motor, esc, supply),
            thrust_n=float(propeller.thrust_n(rf, nf, vf)),
            propeller_torque_nm=float(propeller.torque_nm(rf, nf, vf)))
    n = w / TWO_PI
    return RotorEquilibrium(
        omega_rad_s=w, rpm=60.0 * n, found=res.found,
        electrical=electrical_state(d, w, motor, esc, supply),
        thrust_n=np.asarray(propeller.thrust_n(rho, n, v)),
        propeller_torque_nm=np.asarray(propeller.torque_nm(rho, n, v)))
