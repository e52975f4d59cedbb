"""Datagrams: each message round-trips; what fails parsing, authentication or validation is dropped."""

from __future__ import annotations

import hashlib
import hmac
import json
import random

import pytest

from marlax.deploy import protocol as p

KEY = b"k" * 32
NOW = 1_800_000_000.0


def _positions(stamp: float = NOW) -> p.Positions:
    return p.Positions(
        (p.RobotPosition(0, 100.5, 99.0, 0.25, stamp), p.RobotPosition(1, 100.0, 300.0, None, stamp - 0.01))
    )


MESSAGES = [
    _positions(),
    p.CameraFrame(NOW, (p.RobotPosition(0, 1.0, 2.0, -3.0, NOW),)),
    p.Motion(1, (0.6, 0.8), 10.0),
    p.Motion(0, None, 0.0),
    p.ArenaReset(3, ((100.0, 100.0), (100.0, 300.0))),
    p.ArenaAck(3),
]


@pytest.mark.parametrize("message", MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips_with_its_sender_seq_and_stamp(message):
    data = p.encode(message, KEY, "tracker", 42, NOW)
    envelope = p.Receiver(KEY, clock=lambda: NOW).receive(data)
    assert envelope == p.Envelope("tracker", 42, NOW, message)


def test_the_frame_layout_is_header_payload_then_hmac_over_both():
    data = p.encode(p.ArenaAck(7), KEY, "arena", 5, NOW)
    version, kind, sender, seq, stamp, length = p.HEADER.unpack_from(data)
    assert (version, kind, sender.rstrip(b"\0"), seq, stamp) == (1, p.ARENA_ACK, b"arena", 5, NOW)
    body = data[: p.HEADER.size + length]
    assert json.loads(body[p.HEADER.size :]) == {"episode": 7}
    assert data[len(body) :] == hmac.new(KEY, body, hashlib.sha256).digest()


def _counts(receiver: p.Receiver) -> dict:
    return {reason: n for reason, n in receiver.dropped.items() if n}


def test_forged_garbage_truncated_and_tampered_datagrams_are_dropped_by_reason():
    receiver = p.Receiver(KEY, clock=lambda: NOW)
    good = p.encode(_positions(), KEY, "tracker", 10, NOW)
    forged = p.encode(_positions(), b"x" * 32, "tracker", 11, NOW)  # a sender without the key
    tampered = bytearray(good)
    tampered[p.HEADER.size + 5] ^= 1  # one payload bit changed in transit
    noise = random.Random(3)  # the same garbage every run
    garbage = [noise.randbytes(n) for n in (0, 1, 7, 40, 200, 1400)]
    header_only = good[: p.HEADER.size + 3]
    cut_payload = good[:-1]  # one byte of MAC missing
    long_tail = good + b"\0"
    wrong_version = bytes([2]) + good[1:]
    for data in [forged, bytes(tampered), header_only, cut_payload, long_tail, wrong_version]:
        assert receiver.receive(data) is None
    assert _counts(receiver) == {"unauthenticated": 2, "truncated": 2, "malformed": 2}
    dropped_garbage = sum(receiver.receive(data) is None for data in garbage)
    assert dropped_garbage == len(garbage)
    assert sum(receiver.dropped.values()) == 6 + len(garbage) and receiver.accepted == 0
    # Nothing dropped moved the replay window: the genuine datagram still gets in.
    assert receiver.receive(good) is not None and receiver.accepted == 1


def test_replays_and_out_of_window_stamps_are_dropped_and_do_not_advance_the_window():
    clock = [NOW]
    receiver = p.Receiver(KEY, window_s=1.0, clock=lambda: clock[0])
    first = p.encode(_positions(), KEY, "tracker", 100, NOW)
    second = p.encode(_positions(), KEY, "tracker", 101, NOW)
    assert receiver.receive(first) is not None
    assert receiver.receive(first) is None  # the same datagram again
    assert receiver.receive(p.encode(_positions(), KEY, "tracker", 99, NOW)) is None  # an older one
    assert receiver.receive(second) is not None
    assert receiver.receive(first) is None
    # Another sender has its own sequence.
    assert receiver.receive(p.encode(p.Motion(0, None, 0.0), KEY, "robot0", 5, NOW)) is not None
    old = p.encode(_positions(), KEY, "tracker", 500, NOW - 1.5)
    future = p.encode(_positions(), KEY, "tracker", 501, NOW + 1.5)
    assert receiver.receive(old) is None and receiver.receive(future) is None
    assert _counts(receiver) == {"replayed": 3, "out_of_window": 2}
    # An out-of-window datagram with a high sequence number did not lock out the next good one.
    assert receiver.receive(p.encode(_positions(), KEY, "tracker", 102, NOW)) is not None
    # A datagram recorded now and replayed later fails the window even with a fresh sequence check.
    clock[0] = NOW + 5.0
    assert receiver.receive(p.encode(_positions(), KEY, "tracker", 103, NOW)) is None
    assert receiver.dropped["out_of_window"] == 3 and receiver.accepted == 4


BAD_PAYLOADS = [
    b"not json",
    b"[1, 2]",
    b'{"robots": "many"}',
    b'{"robots": [{"index": 0, "x": 1, "y": 2, "heading": null}]}',  # no stamp
    b'{"robots": [{"index": 0, "x": NaN, "y": 2, "heading": null, "stamp": 1}]}',
    b'{"robots": [{"index": -1, "x": 1, "y": 2, "heading": null, "stamp": 1}]}',
    b'{"robots": [{"index": 0, "x": true, "y": 2, "heading": null, "stamp": 1}]}',
    b'{"robots": [], "extra": 1}',
    b'{"robots": [{"index": 0, "x": 1, "y": 2, "heading": null, "stamp": 1},'
    b' {"index": 0, "x": 1, "y": 2, "heading": null, "stamp": 1}]}',
    b"\xff\xfe",
]


@pytest.mark.parametrize("payload", BAD_PAYLOADS)
def test_an_authenticated_datagram_with_a_bad_payload_is_malformed(payload):
    head = p.HEADER.pack(1, p.POSITIONS, b"tracker".ljust(16, b"\0"), 1, NOW, len(payload))
    data = head + payload + hmac.new(KEY, head + payload, hashlib.sha256).digest()
    receiver = p.Receiver(KEY, clock=lambda: NOW)
    assert receiver.receive(data) is None
    assert _counts(receiver) == {"malformed": 1}
    assert receiver.receive(p.encode(_positions(), KEY, "tracker", 1, NOW)) is not None  # seq 1 still free


@pytest.mark.parametrize(
    "payload",
    [
        {"index": 0, "heading": [1.0, 1.0], "step_px": 10.0},  # not a unit vector
        {"index": 0, "heading": None, "step_px": 10.0},  # a move without a heading
        {"index": 0, "heading": [1.0, 0.0], "step_px": -1.0},
    ],
)
def test_bad_motion_commands_are_malformed(payload):
    body = json.dumps(payload).encode()
    head = p.HEADER.pack(1, p.MOTION, b"robot0".ljust(16, b"\0"), 1, NOW, len(body))
    data = head + body + hmac.new(KEY, head + body, hashlib.sha256).digest()
    receiver = p.Receiver(KEY, clock=lambda: NOW)
    assert receiver.receive(data) is None and receiver.dropped["malformed"] == 1


def test_a_kind_the_socket_does_not_take_is_malformed():
    receiver = p.Receiver(KEY, kinds=(p.POSITIONS,), clock=lambda: NOW)
    assert receiver.receive(p.encode(p.Motion(0, None, 0.0), KEY, "robot0", 1, NOW)) is None
    assert _counts(receiver) == {"malformed": 1}


def test_a_sender_numbers_from_its_start_time_so_a_restart_continues_above():
    first = p.Sender(KEY, "tracker", clock=lambda: NOW)
    receiver = p.Receiver(KEY, clock=lambda: NOW)
    assert receiver.receive(first.pack(_positions())) is not None
    restarted = p.Sender(KEY, "tracker", clock=lambda: NOW)
    assert restarted.seq > first.seq
    assert receiver.receive(restarted.pack(_positions())) is not None
    assert receiver.receive(first.pack(_positions())) is None  # the old run's next datagram: replayed
    with pytest.raises(ValueError, match="1-16 ASCII"):
        p.Sender(KEY, "a-name-that-is-far-too-long")
