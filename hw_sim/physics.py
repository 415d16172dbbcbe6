"""Bench physics: wind tunnel, supply, ESC, motor and propeller integrated in simulated time.

State and equations (the models come from :mod:`models`, the same physics that analysis uses):

- tunnel:   dV/dt = clip((V_set - V) / tau_tunnel, -a_max, a_max)
- ESC:      duty slews towards the commanded duty at ``Esc.slew_per_s``
- electric: V_bus, I_bus, I_m, Q_m from :func:`models.drivetrain.electrical_state`
- rotor:    J domega/dt = Q_m - Q_prop(rho, n, V),  n = omega / 2 pi
- ESC heat: C dT_esc/dt = (1 - eta_esc) P_bus - (T_esc - T_amb) / R_th
- charge:   dQ/dt = I_bus

The rotor equation is integrated with Heun's method (explicit trapezoid) at ``dt_s``
(1 ms by default, 1 kHz): the mechanical time constant J R / Kt^2 of a 10-inch prop
drive is about 30 ms, so the step is 30 times smaller.

The load cells see the thrust and the reaction torque on the motor mount, which is the
shaft torque Q_m (= Q_prop + J domega/dt), plus any calibration load hung on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from models.atmosphere import air_density
from models.drivetrain import electrical_state
from models.esc import Esc
from models.motor import DEFAULT_MOTOR, DCMotor
from models.propeller import APCE_10X7_DIAMETER_M, Propeller
from models.supply import Supply

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class BenchConfig:
    """The simulated bench hardware and room."""

    propeller: Propeller = field(default_factory=lambda: Propeller(APCE_10X7_DIAMETER_M))
    motor: DCMotor = DEFAULT_MOTOR
    esc: Esc = field(default_factory=Esc)
    supply: Supply = field(default_factory=Supply)
    ambient_temperature_k: float = 293.15
    static_pressure_pa: float = 98_000.0
    tunnel_time_constant_s: float = 1.5
    tunnel_max_accel_m_s2: float = 3.0
    tunnel_max_airspeed_m_s: float = 40.0
    esc_thermal_resistance_k_per_w: float = 1.5
    esc_thermal_capacity_j_per_k: float = 40.0
    motor_poles: int = 14
    dt_s: float = 0.001

    def __post_init__(self) -> None:
        if not 0 < self.dt_s <= 0.001:
            raise ValueError("dt_s must be in (0, 1 ms]: the bench is integrated at >= 1 kHz")
        if self.motor_poles < 2 or self.motor_poles % 2:
            raise ValueError("motor_poles must be an even number >= 2")


@dataclass(frozen=True, slots=True)
class BenchState:
    """A snapshot of the bench at simulation time ``t_s`` (SI units)."""

    t_s: float
    airspeed_m_s: float
    density_kg_m3: float
    omega_rad_s: float
    duty: float
    thrust_n: float
    torque_nm: float
    bus_voltage_v: float
    bus_current_a: float
    esc_temperature_k: float
    consumed_mah: float
    rotor_angle_rad: float

    @property
    def rpm(self) -> float:
        return self.omega_rad_s * 60.0 / TWO_PI


class BenchPhysics:
    """Integrates the bench; inputs are set between steps, outputs read from :attr:`state`."""

    def __init__(self, config: BenchConfig | None = None) -> None:
        self.config = cfg = config or BenchConfig()
        self.t_s = 0.0
        self.omega = 0.0
        self.duty = 0.0
        self.duty_command = 0.0
        self.airspeed = 0.0
        self.airspeed_setpoint = 0.0
        self.esc_temperature_k = cfg.ambient_temperature_k
        self.consumed_c = 0.0
        self.angle = 0.0
        self.calibration_thrust_n = 0.0
        self.calibration_torque_nm = 0.0
        self.density = float(air_density(cfg.static_pressure_pa, cfg.ambient_temperature_k))
        self.state = self._snapshot(self._electric(self.duty, self.omega))

    # ---- inputs -------------------------------------------------------------------------
    def set_duty_command(self, duty: float) -> None:
        """The duty the ESC is asked for (0..1); the ESC slews towards it."""
        self.duty_command = min(max(float(duty), 0.0), 1.0)

    def set_airspeed(self, airspeed_m_s: float) -> None:
        """Tunnel set point; the tunnel follows with its own time constant."""
        if not 0.0 <= airspeed_m_s <= self.config.tunnel_max_airspeed_m_s:
            raise ValueError(
                f"tunnel airspeed must be in [0, {self.config.tunnel_max_airspeed_m_s}] m/s"
            )
        self.airspeed_setpoint = float(airspeed_m_s)

    def apply_calibration_load(self, thrust_n: float = 0.0, torque_nm: float = 0.0) -> None:
        """Hang a known load on the cells (a mass on the thrust cell, a moment on the arm)."""
        self.calibration_thrust_n = float(thrust_n)
        self.calibration_torque_nm = float(torque_nm)

    # ---- integration --------------------------------------------------------------------
    def _electric(self, duty: float, omega: float):
        c = self.config
        return electrical_state(duty, omega, c.motor, c.esc, c.supply)

    def _omega_dot(self, duty: float, omega: float, airspeed: float) -> float:
        c = self.config
        el = self._electric(duty, omega)
        q_prop = float(c.propeller.torque_nm(self.density, omega / TWO_PI, airspeed))
        return (el.motor_torque_nm - q_prop) / c.motor.inertia_kg_m2

    def step(self, dt: float | None = None) -> BenchState:
        """Advance by ``dt`` (default ``config.dt_s``) and return the new state."""
        c = self.config
        h = c.dt_s if dt is None else dt
        self.duty = float(c.esc.slew(self.duty, self.duty_command, h))  # scalars in, scalar out
        err = (self.airspeed_setpoint - self.airspeed) / c.tunnel_time_constant_s
        a = min(max(err, -c.tunnel_max_accel_m_s2), c.tunnel_max_accel_m_s2)
        self.airspeed = max(self.airspeed + a * h, 0.0)
        k1 = self._omega_dot(self.duty, self.omega, self.airspeed)
        k2 = self._omega_dot(self.duty, self.omega + h * k1, self.airspeed)
        omega_new = self.omega + 0.5 * h * (k1 + k2)
        self.angle = (self.angle + 0.5 * h * (self.omega + omega_new)) % (TWO_PI * 1e6)
        self.omega = omega_new
        el = self._electric(self.duty, self.omega)
        p_bus = el.bus_voltage_v * el.bus_current_a
        heat = (1.0 - c.esc.efficiency) * max(p_bus, 0.0)
        cool = (self.esc_temperature_k - c.ambient_temperature_k) / c.esc_thermal_resistance_k_per_w
        self.esc_temperature_k += h * (heat - cool) / c.esc_thermal_capacity_j_per_k
        self.consumed_c += h * el.bus_current_a
        self.t_s += h
        self.state = self._snapshot(el)
        return self.state

    def _snapshot(self, el) -> BenchState:
        c = self.config
        n = self.omega / TWO_PI
        thrust = float(c.propeller.thrust_n(self.density, n, self.airspeed))
        return BenchState(
            t_s=self.t_s,
            airspeed_m_s=self.airspeed,
            density_kg_m3=self.density,
            omega_rad_s=self.omega,
            duty=self.duty,
            thrust_n=thrust,
            torque_nm=float(el.motor_torque_nm),
            bus_voltage_v=float(el.bus_voltage_v),
            bus_current_a=float(el.bus_current_a),
            esc_temperature_k=self.esc_temperature_k,
            consumed_mah=self.consumed_c / 3.6,
            rotor_angle_rad=self.angle,
        )
