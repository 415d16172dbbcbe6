"""Fighter-class simulator (RC, WUT and push-over manoeuvres) writing logs with their truth.

``FighterConfig(dynamics="rigid")`` (default): rigid body flown by fly-by-wire laws,
:mod:`hw_sim.fighter.rigid` and :mod:`hw_sim.fighter.fbw`; ``dynamics="point"``: point mass,
:mod:`hw_sim.fighter.sim`. :func:`mismatch_config`: the model-mismatch preset
(:mod:`hw_sim.fighter.mismatch`).
"""

from hw_sim.fighter.aero import FighterAero
from hw_sim.fighter.config import FighterConfig, FighterRun
from hw_sim.fighter.mismatch import MismatchRanges, draw_mismatch, mismatch_config
from hw_sim.fighter.sensors import FighterSensors
from hw_sim.fighter.sim import simulate

__all__ = ["FighterAero", "FighterConfig", "FighterRun", "FighterSensors", "MismatchRanges",
           "draw_mismatch", "mismatch_config", "simulate"]
