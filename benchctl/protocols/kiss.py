"""KISS / BLHeli_32 ESC serial telemetry (``shared/protocols/esc-telemetry.md``).

A frame is 10 bytes, multi-byte fields big-endian (Betaflight ``esc_sensor.c``, ArduPilot
``AP_BLHeli.cpp``)::

    byte 0    temperature, degC (uint8)
    bytes 1-2 voltage, 0.01 V
    bytes 3-4 current, 0.01 A
    bytes 5-6 consumption, mAh
    bytes 7-8 electrical RPM / 100
    byte 9    CRC8 of bytes 0-8: polynomial 0x07, init 0, not reflected, no final XOR

The stream has no start marker: :class:`KissStreamDecoder` slides over the bytes until a
10-byte window passes the CRC and gives plausible values, confirmed by the next frame, where
no other alignment does the same (a stream of identical frames repeats every rotation of
its frame, and some rotations pass the CRC).
"""

from __future__ import annotations

from dataclasses import dataclass

FRAME_BYTES = 10
LOCK_BYTES = 3 * FRAME_BYTES - 1  # a window, its confirmation, and the 9 alignments after it


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _crc_table()


def crc8(data: bytes) -> int:
    """CRC-8 with polynomial x^8 + x^2 + x + 1 (0x07), init 0 (CRC-8/SMBUS; check 0xF4)."""
    crc = 0
    for b in data:
        crc = _TABLE[crc ^ b]
    return crc


@dataclass(frozen=True, slots=True)
class KissFrame:
    """One decoded telemetry frame in the wire units (degC, V, A, mAh, eRPM)."""

    temperature_c: int
    voltage_v: float
    current_a: float
    consumption_mah: int
    erpm: int

    def mechanical_rpm(self, poles: int) -> float:
        """Mechanical rpm = eRPM / (poles / 2)."""
        return self.erpm / (poles / 2)


def decode_frame(frame: bytes) -> KissFrame:
    """Decode one 10-byte frame; ``ValueError`` if the length or the CRC is wrong."""
    if len(frame) != FRAME_BYTES:
        raise ValueError(f"KISS frame must be {FRAME_BYTES} bytes, got {len(frame)}")
    if crc8(frame[:9]) != frame[9]:
        raise ValueError(f"KISS frame CRC mismatch: {frame.hex(' ')}")
    return KissFrame(
        temperature_c=frame[0],
        voltage_v=int.from_bytes(frame[1:3], "big") / 100.0,
        current_a=int.from_bytes(frame[3:5], "big") / 100.0,
        consumption_mah=int.from_bytes(frame[5:7], "big"),
        erpm=int.from_bytes(frame[7:9], "big") * 100,
    )


def encode_frame(
    temperature_c: int, voltage_v: float, current_a: float, consumption_mah: int, erpm: int
) -> bytes:
    """Build one frame (the inverse of :func:`decode_frame`, values saturate at the field size)."""

    def u16(x: float) -> bytes:
        return min(max(int(round(x)), 0), 0xFFFF).to_bytes(2, "big")

    body = (
        bytes((min(max(int(temperature_c), 0), 255),))
        + u16(voltage_v * 100)
        + u16(current_a * 100)
        + u16(consumption_mah)
        + u16(erpm / 100)
    )
    return body + bytes((crc8(body),))


@dataclass(frozen=True)
class Plausibility:
    """Limits a decoded frame must meet to count as real (guards the 1/256 CRC false lock)."""

    max_temperature_c: int = 150
    max_voltage_v: float = 100.0
    max_current_a: float = 300.0

    def accepts(self, f: KissFrame) -> bool:
        return (
            f.temperature_c <= self.max_temperature_c
            and 0.5 <= f.voltage_v <= self.max_voltage_v
            and f.current_a <= self.max_current_a
        )


class KissStreamDecoder:
    """Resynchronising decoder for a KISS telemetry byte stream.

    Counters: ``frames`` decoded, ``skipped_bytes`` slid over while searching for a frame,
    ``resyncs`` times the lock was lost (a window at the expected place failed),
    ``ambiguous`` places where a lock was refused because a rotation of the frames passed
    too.
    """

    def __init__(self, plausibility: Plausibility | None = None) -> None:
        self._buf = bytearray()
        self._plaus = plausibility or Plausibility()
        self.frames = 0
        self.skipped_bytes = 0
        self.resyncs = 0
        self.ambiguous = 0
        self._locked = False

    def _valid(self, window: bytes) -> KissFrame | None:
        if crc8(window[:9]) != window[9]:
            return None
        f = decode_frame(window)
        return f if self._plaus.accepts(f) else None

    def _pair(self, buf: bytearray, i: int) -> KissFrame | None:
        """The frame at ``i`` if it and the window after it both pass."""
        f = self._valid(bytes(buf[i : i + FRAME_BYTES]))
        if f is None or self._valid(bytes(buf[i + FRAME_BYTES : i + 2 * FRAME_BYTES])) is None:
            return None
        return f

    def _lock_at(self, buf: bytearray, i: int) -> KissFrame | None:
        """The frame at ``i`` if the decoder can lock there: it and the next window pass, and
        no window pair starting 1-9 bytes later does. A stream of identical frames (an ESC
        at rest) makes every rotation of its frame repeat too, and a rotation passes the CRC
        when its first bytes, as a polynomial, are a multiple of the CRC's degree-7 factor
        (about 1 in 128 per offset, 9 offsets): 13.31 V, 0 A, 25 degC read from byte 7
        decodes as 2.53 V, 64.05 A, and two such windows in a row confirm each other. Where
        two places pass, the decoder waits (sliding on) until the values change."""
        f = self._pair(buf, i)
        if f is None:
            return None
        if any(self._pair(buf, i + r) is not None for r in range(1, FRAME_BYTES)):
            self.ambiguous += 1
            return None
        return f

    def feed(self, data: bytes) -> list[KissFrame]:
        """Add received bytes; return every frame now complete.

        To lock, a window must pass the CRC and the plausibility check *and* be followed by
        a second frame that does too (a random window passes CRC8 once in 256; two in a row
        once in 65 536), and no other alignment within the next 9 bytes may do the same
        (:meth:`_lock_at`); so a lock waits for ``3 * FRAME_BYTES - 1`` bytes. Once locked,
        each next window only needs to pass by itself."""
        buf = self._buf
        buf += data
        out: list[KissFrame] = []
        i = 0
        n = len(buf)
        while n - i >= FRAME_BYTES:
            if self._locked:
                f = self._valid(bytes(buf[i : i + FRAME_BYTES]))
                if f is None:
                    self.resyncs += 1
                    self._locked = False
            elif n - i < LOCK_BYTES:
                break  # wait for the confirming frame and the other alignments
            else:
                f = self._lock_at(buf, i)
            if f is not None:
                out.append(f)
                self.frames += 1
                self._locked = True
                i += FRAME_BYTES
                continue
            self.skipped_bytes += 1
            i += 1
        del buf[:i]
        return out

    def clear(self) -> None:
        """Forget partial data (after a reconnect)."""
        self._buf.clear()
        self._locked = False
