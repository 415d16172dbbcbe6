"""The bench at run time: devices in, safe commands out, every sample recorded.

Data flow: :mod:`~benchctl.bench.devices` (one driver per device, all reading through
``Device``) -> :mod:`~benchctl.bench.acquisition` (one reader thread per device, one queue)
-> :mod:`~benchctl.bench.controller` (the sweep's phase machine), which passes every sample
to :mod:`~benchctl.bench.safety` (limits and stream watchdog), :mod:`~benchctl.bench.steady`
(the steady-state detector) and the store (:mod:`benchctl.store`). Beside them:
:mod:`~benchctl.bench.tunnel` (the tunnel drive), :mod:`~benchctl.bench.timesync` (board clock
to host clock), :mod:`~benchctl.bench.calibration` (load-cell tare and span),
:mod:`~benchctl.bench.hardware` (opening a bench's devices all or none),
:mod:`~benchctl.bench.simulated` (the same bench on :mod:`hw_sim`), :mod:`~benchctl.bench.live`
and :mod:`~benchctl.bench.monitor` (the live view), :mod:`~benchctl.bench.gcpause` (no GC pause
inside a sample's path).
"""
