"""The one interface of whatever commands the motor: :class:`ThrottleOutput`.

Reading goes through :class:`~benchctl.bench.devices.base.Device`; commanding goes through
this. The unit is the throttle fraction 0..1 (0 idle, 1 full); each driver converts at its
own edge (the DAQ board to a 1000..2000 us pulse, a DroneCAN ESC sends the fraction as its
RawCommand). A sweep plan is written in pulse widths, so :func:`throttle_of_pulse` converts
once, in the controller.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence

from benchctl.samples import Sample

#: the pulse widths of throttle 0 and throttle 1 (the hobby-servo convention)
IDLE_US = 1000
FULL_US = 2000


def check_throttle(fraction: float) -> float:
    """``fraction`` as a float, or ``ValueError`` if it is not in 0..1 (NaN included)."""
    f = float(fraction)
    if not 0.0 <= f <= 1.0:
        raise ValueError(f"throttle must be in 0..1, got {fraction}")
    return f


def throttle_of_pulse(pulse_us: float) -> float:
    """1000..2000 us -> 0..1."""
    return (float(pulse_us) - IDLE_US) / (FULL_US - IDLE_US)


def pulse_of_throttle(fraction: float) -> int:
    """0..1 -> the nearest whole pulse in 1000..2000 us."""
    return int(round(IDLE_US + check_throttle(fraction) * (FULL_US - IDLE_US)))


class ThrottleOutput(ABC):
    """A device that takes the motor command (mixed into a :class:`Device` driver).

    The controller calls :meth:`arm` once, then :meth:`set_throttle` whenever the set point
    moves and :meth:`keep_alive` every 50 ms, and :meth:`safe_idle` in a ``finally``. The
    command methods raise :class:`~benchctl.errors.DeviceDisconnected` when the link is
    gone and ``ValueError`` for a throttle outside 0..1.
    """

    #: what the output is called in failure lines ("DAQ", "DroneCAN")
    output_label: str = "output"
    #: the plan's ``[esc] command`` value that selects this output ("pwm", "dronecan")
    command_name: str = ""

    @abstractmethod
    def arm(self) -> None:
        """Make the output obey throttle commands (it starts at idle)."""

    @abstractmethod
    def set_throttle(self, fraction: float) -> None:
        """Command ``fraction`` (0..1) of full throttle."""

    @abstractmethod
    def keep_alive(self) -> None:
        """Tell the output the host is alive (it idles by itself when this stops)."""

    @abstractmethod
    def disarm(self) -> None:
        """Stop obeying throttle commands; the output goes to idle."""

    def idle_confirmed(self, samples: Sequence[Sample]) -> bool:
        """Whether ``samples`` show this output idle and disarmed; ``True`` for an output
        that reports nothing of the kind (there is nothing to wait for)."""
        return True

    def safe_idle(self) -> list[str]:
        """Throttle 0, then disarm; each step tried even if the other fails.

        Returns the failures, one line each (empty when both steps went out). Call it in a
        ``finally``: it never raises an ``Exception``."""
        steps: tuple[tuple[str, Callable[[], None]], ...] = (
            ("throttle 0", lambda: self.set_throttle(0.0)),
            ("disarm", self.disarm),
        )
        failures: list[str] = []
        for what, step in steps:
            try:
                step()
            except Exception as exc:  # any failure: the next step must still be tried
                failures.append(f"{self.output_label} {what} failed: {exc}")
        return failures
