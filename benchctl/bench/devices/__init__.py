"""Device drivers: one abstract :class:`~benchctl.bench.devices.base.Device`, one module per device.

- :mod:`benchctl.bench.devices.daq`: the bench DAQ board (serial, ``bench-daq.md``)
- :mod:`benchctl.bench.devices.kiss`: KISS / BLHeli_32 ESC telemetry (serial)
- :mod:`benchctl.bench.devices.dronecan`: DroneCAN ESC (CAN through any python-can interface)
"""

from benchctl.bench.devices.base import Device, DeviceStats

__all__ = ["Device", "DeviceStats"]
