"""Pure-physics models of the bench: atmosphere, propeller, motor, ESC, supply, drivetrain.

SI units throughout; no I/O and no fitting (the fits and the model file are in
:mod:`estimation.propulsion`). Depends on numpy, and on scipy.stats for the t quantile of
:meth:`models.curvefit.CurveFit.predict_band`. The rotor equilibrium of every user (plan
preview, simulator steady points, operating point) is :mod:`models.equilibrium`.
"""

from models.atmosphere import AtmosphereState, air_density, airspeed_from_dynamic_pressure, isa
from models.drivetrain import ElectricalState, electrical_state, shaft_acceleration
from models.esc import Esc
from models.motor import DEFAULT_MOTOR, DCMotor
from models.propeller import APCE_10X7, APCE_10X7_DIAMETER_M, Propeller, PropellerCoefficients
from models.supply import Supply

__all__ = [
    "APCE_10X7",
    "APCE_10X7_DIAMETER_M",
    "DEFAULT_MOTOR",
    "AtmosphereState",
    "DCMotor",
    "ElectricalState",
    "Esc",
    "Propeller",
    "PropellerCoefficients",
    "Supply",
    "air_density",
    "airspeed_from_dynamic_pressure",
    "electrical_state",
    "isa",
    "shaft_acceleration",
]
