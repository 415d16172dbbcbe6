"""Property-based tests of every wire parser (issue 16, item 5): NMEA framing, the BDAQ
sentences, KISS telemetry with its CRC8 and DroneCAN ESC transfers, and the stream
decoders the drivers use (``LineSplitter``, ``KissStreamDecoder``, ``TransferDecoder``).

Three kinds of property, each on hypothesis-drawn inputs:

(a) round trip: what the simulator's emitter (``hw_sim``) or the protocol's own encoder puts
    on the wire decodes to the same values, exactly for integers and within the wire
    quantisation for scaled or float16 fields;
(b) any bytes: a decoder returns or raises only its documented error type, and a stream
    decoder finds the next valid frame after garbage;
(c) a single bit flip in a checked frame is always detected (XOR checksum, CRC8, CRC16).

Truths: ``shared/protocols``, the simulator's own codecs, IEEE float16, CRC linearity.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import uuid
from collections.abc import Iterator

import can
import dronecan
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from benchctl.protocols import bdaq, nmea
from benchctl.protocols import dronecan_esc as dc
from benchctl.protocols.kiss import (
    FRAME_BYTES,
    LOCK_BYTES,
    KissFrame,
    KissStreamDecoder,
    Plausibility,
    crc8,
    decode_frame,
    encode_frame,
)
from hw_sim.daq_board import _line as sim_line
from hw_sim.dronecan_esc import DroneCanEscEmulator
from hw_sim.faults import FaultSet
from hw_sim.kiss_esc import kiss_frame
from hw_sim.physics import TWO_PI, BenchPhysics

# sized for ~10 s of CPU for the module (wall time about twice that on a busy 2-core machine)
FAST = settings(max_examples=60, deadline=None)
SLOW = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

U16 = st.integers(0, 0xFFFF)
U32 = st.integers(0, 0xFFFFFFFF)
I24 = st.integers(-(1 << 23), (1 << 23) - 1)
ANY_INT = st.integers(-(10**9), 10**9)
# printable ASCII; '$' starts a sentence for the splitter, ',' separates fields
TEXT = st.text(st.characters(min_codepoint=0x20, max_codepoint=0x7E, exclude_characters="$,"),
               max_size=24)
ERR_TEXT = st.text(st.characters(min_codepoint=0x20, max_codepoint=0x7E,
                                 exclude_characters="$"), max_size=40)


def flips(data: bytes) -> list[bytes]:
    """Every copy of ``data`` with exactly one bit inverted, the last byte's bits first."""
    n = int.from_bytes(data, "big")
    return [(n ^ (1 << k)).to_bytes(len(data), "big") for k in range(8 * len(data))]


@st.composite
def chunks(draw: st.DrawFn, data: bytes) -> list[bytes]:
    """``data`` cut at hypothesis-chosen places (as reads off a serial port come)."""
    cuts = sorted(draw(st.lists(st.integers(0, len(data)), max_size=6)))
    edges = [0, *cuts, len(data)]
    return [data[a:b] for a, b in itertools.pairwise(edges)]


@st.composite
def mutated(draw: st.DrawFn, base: st.SearchStrategy[bytes]) -> bytes:
    """A valid wire unit with a few random byte replacements, insertions or deletions."""
    data = bytearray(draw(base))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(("set", "insert", "delete")))
        i = draw(st.integers(0, len(data)))
        b = draw(st.sampled_from(b"$*,-+ 0129AFaf\r\n\x00\x7f\x80\xff"))
        if op == "insert":
            data.insert(i, b)
        elif i < len(data) and op == "set":
            data[i] = b
        elif i < len(data):
            del data[i]
    return bytes(data)


# ---- NMEA framing -----------------------------------------------------------------------

ASCII_BODY = st.text(st.characters(max_codepoint=0x7F), max_size=nmea.MAX_LINE_BYTES - 6).map(
    str.encode)


@FAST
@given(ASCII_BODY)
def test_nmea_round_trip_and_every_single_bit_flip_is_a_frame_error(body: bytes) -> None:
    line = nmea.frame(body)
    assert len(line) == len(body) + 6 <= nmea.MAX_LINE_BYTES
    assert nmea.unframe(line) == body
    assert nmea.unframe(line[:-2] + b"\n") == body  # a bare LF is tolerated
    for bad in flips(line):
        with pytest.raises(nmea.FrameError):
            nmea.unframe(bad)


LINES = st.one_of(st.binary(max_size=140), mutated(ASCII_BODY.map(nmea.frame)),
                  ASCII_BODY.map(lambda b: b"$" + b), st.binary(max_size=114).map(nmea.frame))


@FAST
@given(LINES)
def test_nmea_unframe_any_bytes_body_or_frame_error(line: bytes) -> None:
    try:
        body = nmea.unframe(line)
    except nmea.FrameError as exc:
        assert isinstance(exc.fault, nmea.FrameFault)
        return
    # a line it accepts is exactly the framing of the body it returns
    assert line.rstrip(b"\r\n") == nmea.frame(body).rstrip(b"\r\n")
    assert body.isascii() and len(line) <= nmea.MAX_LINE_BYTES


# ---- BDAQ sentences ---------------------------------------------------------------------

RECORDS = st.one_of(
    st.builds(bdaq.LoadCells, U16, U32, I24, I24),
    st.builds(bdaq.Tach, U16, U32, st.integers(0, 10**7), st.integers(1, 16)),
    st.builds(bdaq.Power, U16, U32, st.integers(0, 60_000), st.integers(-200_000, 200_000)),
    st.builds(bdaq.Air, U16, U32, st.integers(-10**6, 10**6), st.integers(-4000, 6000),
              st.integers(50_000, 110_000)),
    st.builds(bdaq.Output, U32, st.integers(900, 2100), st.integers(0, 1)),
    st.builds(bdaq.Status, U32, st.integers(0, 1), st.integers(0, 1), st.integers(0, 10**6),
              st.sampled_from([None, 10, 80, 320, 1000])),
    st.builds(bdaq.Hello, st.integers(0, 99), TEXT, TEXT),
    # the long HELLO: the rates a board states (docs/protocol-bdaq.md)
    st.builds(bdaq.Hello, st.integers(0, 99), TEXT, TEXT, st.integers(0, 1000),
              st.integers(0, 1000), st.integers(0, 1000), st.integers(0, 15)),
    st.builds(bdaq.Error, st.integers(0, 9), ERR_TEXT),
)
NAMES = {bdaq.LoadCells: "LC", bdaq.Tach: "RPM", bdaq.Power: "PWR", bdaq.Air: "AIR",
         bdaq.Output: "OUT", bdaq.Status: "STAT", bdaq.Hello: "HELLO", bdaq.Error: "ERR"}


def sim_sentence(rec: bdaq.BoardSentence) -> bytes:
    """The line the simulated board writes for ``rec`` (its own codec, hw_sim.daq_board)."""
    fields = [getattr(rec, f) for f in rec.__slots__]
    while fields and fields[-1] is None:  # the optional trailing fields it does not state
        fields.pop()
    return sim_line(",".join(["BDAQ", NAMES[type(rec)], *map(str, fields)]))


@FAST
@given(RECORDS)
def test_bdaq_simulator_sentence_parses_back_exactly_and_a_bit_flip_is_dropped(
        rec: bdaq.BoardSentence) -> None:
    line = sim_sentence(rec)
    assume(len(line) <= nmea.MAX_LINE_BYTES)
    assert bdaq.parse_line(line) == rec
    for bad in flips(line):
        with pytest.raises(nmea.FrameError):
            bdaq.parse_line(bad)


FIELD = st.one_of(ANY_INT.map(str), st.text("0123456789-+ _.xA*", max_size=6),
                  st.integers(-(2**40), 2**40).map(str))
WEIRD = st.sampled_from(["+1", " 1", "1 ", "1_0", "-", "--1", "0x1", "1e3", "", "\u0661"])
ARITY = {"LC": 4, "RPM": 4, "PWR": 4, "AIR": 5, "OUT": 3, "STAT": 4}
NUMERIC = list(ARITY)
# the right field count with now and then a number Python's int() takes but the grammar not
NEAR_VALID = st.sampled_from(NUMERIC).flatmap(lambda name: st.lists(
    st.one_of(U32.map(str), U32.map(str), WEIRD), min_size=ARITY[name],
    max_size=ARITY[name]).map(lambda f: ",".join(["BDAQ", name, *f]).encode()))
BODIES = st.builds(
    lambda talker, name, fields: ",".join([talker, name, *fields]).encode(),
    st.sampled_from(["BDAQ", "BDAQ", "BDAQ", "bdaq", "BDAQX", ""]),
    st.sampled_from([*NUMERIC, "HELLO", "ERR", "PING", "", "LCX"]),
    st.lists(FIELD, max_size=7))
DECIMAL = re.compile(rb"-?[0-9]+")


def check_grammar(body: bytes, rec: bdaq.BoardSentence) -> None:
    """An accepted numeric sentence is the talker, its name and decimal integers only."""
    fields = body.split(b",")
    assert fields[0] == bdaq.TALKER and fields[1] == NAMES[type(rec)].encode()
    if not isinstance(rec, bdaq.Hello | bdaq.Error):
        assert len(fields) == 2 + len(rec.__slots__)
        assert all(DECIMAL.fullmatch(f) for f in fields[2:]), body
    # the unsigned ranges parse_body promises for seq and t_us
    if hasattr(rec, "seq"):
        assert 0 <= rec.seq <= 0xFFFF
    if hasattr(rec, "t_us"):
        assert 0 <= rec.t_us <= 0xFFFFFFFF


@FAST
@given(st.one_of(BODIES, NEAR_VALID, mutated(BODIES), ASCII_BODY))
def test_bdaq_parse_body_record_or_sentence_error(body: bytes) -> None:
    try:
        rec = bdaq.parse_body(body)
    except bdaq.SentenceError as exc:
        assert isinstance(exc.fault, bdaq.SentenceFault)
        return
    assert isinstance(rec, bdaq.BoardSentence)
    check_grammar(body, rec)


@FAST
@given(st.one_of(LINES, BODIES.map(nmea.frame), mutated(BODIES.map(nmea.frame)),
                 mutated(RECORDS.map(sim_sentence))))
def test_bdaq_parse_line_any_bytes_only_documented_errors(line: bytes) -> None:
    try:
        rec = bdaq.parse_line(line)
    except (nmea.FrameError, bdaq.SentenceError):
        return
    check_grammar(nmea.unframe(line), rec)


@st.composite
def garbage_then_sentences(draw: st.DrawFn) -> tuple[bytes, list[bytes], list[bytes]]:
    """Garbage bytes, then valid sentences; the whole stream cut into reads."""
    garbage = draw(st.one_of(st.binary(max_size=300), mutated(RECORDS.map(sim_sentence))))
    lines = [ln for ln in draw(st.lists(RECORDS.map(sim_sentence), min_size=1, max_size=4))
             if len(ln) <= nmea.MAX_LINE_BYTES]
    assume(lines)
    stream = garbage + b"".join(lines)
    return garbage, lines, draw(chunks(stream))


@SLOW
@given(garbage_then_sentences())
def test_line_splitter_resynchronises_after_garbage(
        case: tuple[bytes, list[bytes], list[bytes]]) -> None:
    garbage, lines, reads = case
    sp = nmea.LineSplitter()
    out = [ln for r in reads for ln in sp.feed(r)]
    assert b"".join(out) == garbage + b"".join(lines)  # no byte lost, none invented
    assert out[len(out) - len(lines):] == lines  # every valid sentence comes out whole
    for ln in out[: len(out) - len(lines)]:
        try:
            check_grammar(nmea.unframe(ln), bdaq.parse_line(ln))
        except (nmea.FrameError, bdaq.SentenceError):
            pass


# ---- KISS telemetry ---------------------------------------------------------------------

PLAUSIBLE = Plausibility()
KISS_VALUES = st.tuples(st.integers(0, 255), st.floats(0.0, 655.35), st.floats(0.0, 655.35),
                        st.integers(0, 0xFFFF), st.integers(0, 6_553_500))
# values a real ESC sends, inside the stream decoder's plausibility limits
KISS_REAL = st.tuples(st.integers(0, 150), st.floats(0.5, 100.0), st.floats(0.0, 300.0),
                      st.integers(0, 0xFFFF), st.integers(0, 6_553_500)).map(
    lambda v: encode_frame(*v))


@FAST
@given(KISS_VALUES)
def test_kiss_round_trip_within_wire_quantisation_and_a_bit_flip_fails_the_crc(
        v: tuple) -> None:
    temp, volt, amp, mah, erpm = v
    frame = kiss_frame(temp, volt, amp, mah, erpm)  # the simulated ESC's own encoder
    assert frame == encode_frame(temp, volt, amp, mah, erpm)
    f = decode_frame(frame)
    assert f.temperature_c == temp and f.consumption_mah == mah
    assert abs(f.voltage_v - volt) <= 0.005 + 1e-9  # 0.01 V steps, rounded to nearest
    assert abs(f.current_a - amp) <= 0.005 + 1e-9
    assert abs(f.erpm - erpm) <= 50  # 100 eRPM steps
    for bad in flips(frame):
        with pytest.raises(ValueError, match="CRC"):
            decode_frame(bad)


@FAST
@given(st.floats(655.36, 1e6), st.floats(-1e6, -0.01))
def test_kiss_encoder_saturates_never_wraps(big: float, negative: float) -> None:
    f = decode_frame(encode_frame(300, big, negative, 70_000, 10**8))
    assert (f.temperature_c, f.voltage_v, f.current_a) == (255, 655.35, 0.0)
    assert (f.consumption_mah, f.erpm) == (0xFFFF, 6_553_500)


@FAST
@given(st.one_of(st.binary(max_size=12), st.binary(min_size=9, max_size=9).map(
    lambda b: b + bytes((crc8(b),))), mutated(KISS_VALUES.map(lambda v: encode_frame(*v)))))
def test_kiss_decode_any_bytes_frame_or_value_error(data: bytes) -> None:
    try:
        f = decode_frame(data)
    except ValueError:
        assert len(data) != FRAME_BYTES or crc8(data[:9]) != data[9]
        return
    # a frame it accepts is exactly the encoding of the values it returns
    assert encode_frame(f.temperature_c, f.voltage_v, f.current_a, f.consumption_mah,
                        f.erpm) == data


def test_kiss_crc8_catches_every_error_of_up_to_three_bits_in_a_frame() -> None:
    """The CRC is linear (init 0, no final XOR): an error pattern e is missed iff
    crc8(e[:9]) == e[9], whatever the frame. x^8 + x^2 + x + 1 = (x + 1) p(x), p of period
    127: every odd-weight and every 2-bit error within 127 bits is caught, so all 80 single,
    3 160 double and 82 160 triple bit errors of a 10-byte frame are checked here."""

    def missed(bits: tuple[int, ...]) -> bool:
        e = sum(1 << b for b in bits).to_bytes(FRAME_BYTES, "big")
        return crc8(e[:9]) == e[9]

    n_bits = 8 * FRAME_BYTES
    for k in (1, 2, 3):
        assert not any(missed(c) for c in itertools.combinations(range(n_bits), k)), k


@FAST
@given(st.lists(st.one_of(st.binary(max_size=40), KISS_REAL), max_size=8).map(b"".join)
       .flatmap(chunks))
def test_kiss_stream_any_bytes_never_raises_and_accounts_for_every_byte(
        reads: list[bytes]) -> None:
    dec = KissStreamDecoder()
    out: list[KissFrame] = []
    for r in reads:
        out += dec.feed(r)
    n = sum(map(len, reads))
    assert dec.frames == len(out)
    assert all(PLAUSIBLE.accepts(f) for f in out)
    left = n - dec.skipped_bytes - FRAME_BYTES * dec.frames
    assert 0 <= left < LOCK_BYTES  # at most a frame, its confirmation and 9 bytes wait


def lockable_windows(stream: bytes, starts: range | list[int]) -> list[int]:
    """The window starts among ``starts`` where the decoder could lock (CRC and plausible)."""
    found = []
    for i in starts:
        w = stream[i : i + FRAME_BYTES]
        if len(w) == FRAME_BYTES and crc8(w[:9]) == w[9] and PLAUSIBLE.accepts(decode_frame(w)):
            found.append(i)
    return found


@st.composite
def garbage_then_frames(draw: st.DrawFn) -> tuple[bytes, list[bytes], list[bytes]]:
    garbage = draw(st.binary(max_size=60))
    frames = draw(st.lists(KISS_REAL, min_size=3, max_size=5))  # a lock needs 3 frames' bytes
    stream = garbage + b"".join(frames)
    # a window in the garbage that passes CRC and plausibility (1 in ~300) can lock the
    # decoder on the wrong place, and one across two frames makes their lock ambiguous;
    # this property is about the streams where neither happens
    g = len(garbage)
    assume(not lockable_windows(stream, [i for i in range(len(stream)) if i < g or (i - g) % 10]))
    return garbage, frames, draw(chunks(stream))


@SLOW
@given(garbage_then_frames())
def test_kiss_stream_resynchronises_after_garbage(
        case: tuple[bytes, list[bytes], list[bytes]]) -> None:
    garbage, frames, reads = case
    dec = KissStreamDecoder()
    out = [f for r in reads for f in dec.feed(r)]
    assert out == [decode_frame(f) for f in frames]
    assert dec.skipped_bytes == len(garbage) and dec.resyncs == 0


@SLOW
@given(st.lists(KISS_REAL, min_size=4, max_size=7), st.data())
def test_kiss_stream_drops_a_flipped_frame_and_relocks(frames: list[bytes],
                                                       data: st.DataObject) -> None:
    k = data.draw(st.integers(0, len(frames) - 4), label="corrupted frame")  # 3 to relock on
    bit = data.draw(st.integers(0, 8 * FRAME_BYTES - 1), label="bit")
    sent = [*frames[:k], flips(frames[k])[bit], *frames[k + 1 :]]
    stream = b"".join(sent)
    misaligned = [i for i in range(len(stream)) if i % FRAME_BYTES]
    assume(not lockable_windows(stream, misaligned))  # no false lock between frames
    dec = KissStreamDecoder()
    out = [f for r in data.draw(chunks(stream), label="reads") for f in dec.feed(r)]
    before = frames[:k] if k >= 2 else []  # frame 0 is only emitted once frame 1 confirms it
    assert out == [decode_frame(f) for f in [*before, *frames[k + 1 :]]]
    assert dec.resyncs == (1 if k >= 2 else 0)
    assert dec.skipped_bytes == FRAME_BYTES * (2 if k == 1 else 1)


def test_kiss_stream_at_rest_read_from_a_rotation_is_not_decoded_as_the_rotation() -> None:
    """An ESC at rest sends the same frame again and again, so every rotation of it repeats
    too; read from byte 7, 13.31 V, 0 A, 25 degC passes the CRC and the plausibility check
    as 2.53 V and 64.05 A, twice in a row (the old decoder's lock). The decoder waits while
    the true and the rotated alignments both pass, and locks on the true one once the
    voltage moves."""
    rest = encode_frame(25, 13.31, 0.0, 123, 0)
    rotated = (rest * 3)[7:17]
    assert crc8(rotated[:9]) == rotated[9] and PLAUSIBLE.accepts(decode_frame(rotated))
    moving = [encode_frame(25, 13.31 + 0.01 * k, 0.0, 123, 0) for k in range(1, 5)]
    dec = KissStreamDecoder()
    assert dec.feed((rest * 6)[7:]) == []
    assert dec.ambiguous > 0
    out = dec.feed(b"".join(moving))
    assert out and all(f.current_a == 0.0 and f.temperature_c == 25 for f in out)
    assert [f.voltage_v for f in out][-4:] == [13.32, 13.33, 13.34, 13.35]


@SLOW
@given(KISS_REAL, st.integers(1, 6), st.integers(0, FRAME_BYTES - 1),
       st.lists(KISS_REAL, min_size=3, max_size=5, unique=True), st.data())
def test_kiss_stream_never_decodes_a_frame_that_was_not_sent(
        rest: bytes, repeats: int, start: int, moving: list[bytes],
        data: st.DataObject) -> None:
    """Identical frames read from any byte, then changing ones: whatever is decoded is a
    frame that was sent (a rotation that passes the CRC is refused, not decoded)."""
    stream = (rest * (repeats + 1))[start:] + b"".join(moving)
    dec = KissStreamDecoder()
    out = [f for r in data.draw(chunks(stream), label="reads") for f in dec.feed(r)]
    sent = {decode_frame(f) for f in [rest, *moving]}
    assert set(out) <= sent


# ---- DroneCAN ESC -----------------------------------------------------------------------

F16_MAX = 65504.0
# NaN too: a NaN reading must reach the safety monitor as NaN, not as a number
F16 = st.one_of(st.floats(-F16_MAX, F16_MAX, allow_nan=False), st.just(math.nan))
STATUS = st.fixed_dictionaries(dict(
    error_count=U32, voltage=F16, current=F16, temperature=F16,
    rpm=st.integers(-(1 << 17), (1 << 17) - 1), power_rating_pct=st.integers(0, 127),
    esc_index=st.integers(0, 31)))
NODE = st.integers(1, 127)
TID = st.integers(0, 31)


def status_frames(values: dict, node: int, tid: int) -> list[can.Message]:
    """An esc.Status as the simulated ESC node (hw_sim.dronecan_esc) sends it."""
    tr = dronecan.transport.Transfer(
        payload=dronecan.uavcan.equipment.esc.Status(**values), source_node_id=node,
        transfer_id=tid, transfer_priority=dc.PRIORITY_MEDIUM)
    return dc.to_can_messages(tr)


def delivered(dec: dc.TransferDecoder, msgs: list[can.Message]) -> list[tuple]:
    return [r for m in msgs if (r := dec.feed(m, 0.0)) is not None]


def f16_close(decoded: float, sent: float) -> bool:
    """``decoded`` is a float16 value within half a float16 step of ``sent`` (plus one
    float32 step: dronecan goes float64 -> float32 -> float16, a double rounding)."""
    if math.isnan(sent):
        return math.isnan(decoded)
    mag = abs(sent)
    # float16: 10 fraction bits, smallest normal 2**-14, subnormal step 2**-24
    step16 = 2.0 ** (max(math.frexp(mag)[1] - 1, -14) - 10) if mag else 2.0**-24
    step32 = float(np.spacing(np.float32(mag)))
    return float(np.float16(decoded)) == decoded and \
        abs(decoded - sent) <= 0.5 * step16 + step32


@FAST
@given(STATUS, NODE, TID)
def test_dronecan_status_round_trip_float16(values: dict, node: int, tid: int) -> None:
    msgs = status_frames(values, node, tid)
    assert len(msgs) == 3  # 14 bytes + CRC: a multi-frame transfer
    (done,) = delivered(dc.TransferDecoder(), msgs)
    payload, src, got_tid = done
    s = dc.status_of(payload, src)
    assert s is not None and (src, got_tid) == (node, tid)
    assert (s.error_count, s.rpm, s.power_rating_pct, s.esc_index) == (
        values["error_count"], values["rpm"], values["power_rating_pct"], values["esc_index"])
    for got, key in ((s.voltage_v, "voltage"), (s.current_a, "current"),
                     (s.temperature_k, "temperature")):
        assert f16_close(got, values[key]), (key, got, values[key])


@pytest.fixture(scope="module")
def can_pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    """Two ends of one python-can virtual bus."""
    channel = f"props-{uuid.uuid4().hex[:8]}"
    tx, rx = can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual",
                                                                    channel=channel)
    yield tx, rx
    tx.shutdown()
    rx.shutdown()


@FAST
@given(F16, F16, st.floats(0.0, F16_MAX), st.floats(-13_000.0, 13_000.0), st.floats(0.0, 1.0),
       st.integers(0, 31))
def test_dronecan_simulated_esc_node_status_decodes(
        can_pair: tuple[can.BusABC, can.BusABC], volt: float, amp: float, kelvin: float,
        omega: float, duty: float, index: int) -> None:
    """What hw_sim's ESC node publishes from its physics state decodes within float16."""
    tx, rx = can_pair
    phys = BenchPhysics()
    phys.state = dataclasses.replace(phys.state, bus_voltage_v=volt, bus_current_a=amp,
                                     esc_temperature_k=kelvin, omega_rad_s=omega, duty=duty)
    DroneCanEscEmulator(phys, tx, FaultSet([]), np.random.default_rng(0), node_id=42,
                        esc_index=index).tick(0.0)
    dec = dc.TransferDecoder()
    done = [r for _ in range(3) if (m := rx.recv(timeout=1.0)) is not None
            and (r := dec.feed(m, 0.0)) is not None]
    assert len(done) == 1 and rx.recv(timeout=0.0) is None
    s = dc.status_of(done[0][0], done[0][1])
    assert s is not None and (s.node_id, s.esc_index) == (42, index)
    assert (s.rpm, s.power_rating_pct) == (round(omega * 60 / TWO_PI), round(100 * duty))
    assert f16_close(s.voltage_v, volt) and f16_close(s.current_a, amp)
    assert f16_close(s.temperature_k, kelvin)


@FAST
@given(st.lists(st.floats(-0.5, 1.5), min_size=1, max_size=20), NODE, TID)
def test_dronecan_raw_command_round_trip(throttles: list[float], node: int, tid: int) -> None:
    (done,) = delivered(dc.TransferDecoder(), dc.raw_command(throttles, node, tid))
    payload, src, got_tid = done
    assert (src, got_tid) == (node, tid)
    for i, t in enumerate(throttles):
        got = dc.throttle_of(payload, i)
        assert got is not None
        assert abs(got - min(max(t, 0.0), 1.0)) <= 0.5 / dc.RAW_COMMAND_MAX + 1e-12
    assert dc.throttle_of(payload, len(throttles)) is None
    assert dc.status_of(payload, src) is None


KNOWN_DTIDS = st.sampled_from([dc.STATUS_DTID, dc.RAW_COMMAND_DTID, 341, 1063, 0, 0xFFFF])
CAN_IDS = st.one_of(
    st.integers(0, (1 << 29) - 1),
    st.builds(lambda p, d, n: p << 24 | d << 8 | n, st.integers(0, 31), KNOWN_DTIDS, NODE))
TAILS = st.builds(lambda flags, tid: flags | tid,
                  st.sampled_from([0xC0, 0x80, 0xA0, 0x40, 0x60, 0x00, 0x20, 0xE0]), TID)
CAN_FRAMES = st.builds(
    lambda arb, data, tail, ext, rtr: can.Message(
        arbitration_id=arb if ext else arb & 0x7FF, data=(data + bytes((tail,)))[-8:],
        is_extended_id=ext, is_remote_frame=rtr),
    CAN_IDS, st.binary(max_size=8), TAILS, st.booleans(), st.booleans())


def check_payload(payload: object, node: int) -> None:
    """What the driver does with a delivered payload must not raise either."""
    s = dc.status_of(payload, node)
    assert s is None or isinstance(s, dc.EscStatus)
    for i in range(21):
        t = dc.throttle_of(payload, i)
        assert t is None or 0.0 <= t <= 1.0


@FAST
@given(st.lists(CAN_FRAMES, max_size=12), STATUS, NODE, TID)
def test_dronecan_any_frames_then_a_valid_status_is_decoded(
        garbage: list[can.Message], values: dict, node: int, tid: int) -> None:
    dec = dc.TransferDecoder()
    for m in garbage:  # never raises: a bad frame is counted, an odd one ignored
        r = dec.feed(m, 0.0)
        if r is not None:
            check_payload(r[0], r[1])
    assert 0 <= dec.bad_frames <= len(garbage)
    (done,) = delivered(dec, status_frames(values, node, tid))
    s = dc.status_of(done[0], done[1])
    assert s is not None and s.rpm == values["rpm"] and done[1:] == (node, tid)


@settings(max_examples=8, deadline=None)
@given(STATUS, NODE, TID)
def test_dronecan_every_single_bit_flip_in_a_status_is_not_delivered(
        values: dict, node: int, tid: int) -> None:
    """CRC16 (multi-frame transfer CRC) catches every flipped payload bit; a flipped tail-byte
    bit (start, end, toggle, transfer id) breaks the reassembly instead. Either way nothing is
    delivered, and the next transfer decodes."""
    msgs = status_frames(values, node, tid)
    nxt = status_frames(values, node, (tid + 1) % 32)
    for k, m in enumerate(msgs):
        for i, bad in enumerate(flips(bytes(m.data))):
            corrupted = [*msgs[:k], can.Message(arbitration_id=m.arbitration_id, data=bad,
                                                is_extended_id=True), *msgs[k + 1 :]]
            dec = dc.TransferDecoder()
            assert delivered(dec, corrupted) == [], (k, i)
            if i >= 8:  # flips() counts bits from the end: a payload or CRC bit, not the tail
                assert dec.bad_frames == 1, (k, i)
            (done,) = delivered(dec, nxt)
            assert done[2] == (tid + 1) % 32
