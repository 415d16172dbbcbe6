"""Device drivers: one abstract :class:`~benchctl.bench.devices.base.Device`, one module per device.

- :mod:`benchctl.bench.devices.base`: :class:`Device`, the one reading interface
- :mod:`benchctl.bench.devices.throttle`: :class:`ThrottleOutput`, the one commanding interface
- :mod:`benchctl.bench.devices.registry`: the device kinds by name (``"daq"``, ``"kiss"``,
  ``"dronecan"``), as python-can's interface registry
- :mod:`benchctl.bench.devices.daq`: the bench DAQ board (serial, ``bench-daq.md``)
- :mod:`benchctl.bench.devices.kiss`: KISS / BLHeli_32 ESC telemetry (serial)
- :mod:`benchctl.bench.devices.dronecan`: DroneCAN ESC (CAN through any python-can interface)
"""

from benchctl.bench.devices.base import Device, DeviceStats
from benchctl.bench.devices.registry import DEVICE_KINDS, create, device_class
from benchctl.bench.devices.throttle import ThrottleOutput

__all__ = ["DEVICE_KINDS", "Device", "DeviceStats", "ThrottleOutput", "create", "device_class"]
