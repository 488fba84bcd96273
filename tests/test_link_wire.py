"""quad_sitl.link.wire.send writes the bytes pymavlink's ``mav.send`` writes, for every message
of the ardupilotmega dialect, with random field values (decoded by pymavlink from random
payloads, so every type, array and char field takes the form pymavlink gives it)."""

from __future__ import annotations

import random
import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.link import wire


class Sink:
    def __init__(self):
        self.out = []

    def write(self, buf) -> None:
        self.out.append(bytes(buf))


def random_message(cls, rng: random.Random, zero_tail: int):
    """A ``cls`` message as pymavlink decodes it from a random payload whose last ``zero_tail``
    bytes are 0 (MAVLink2 cuts them on the wire)."""
    size = cls.unpacker.size
    payload = bytearray(rng.getrandbits(8) for _ in range(size))
    for i in range(max(0, size - zero_tail), size):
        payload[i] = 0
    head = struct.pack("<BBBBBBBHB", 253, size, 0, 0, 7, 1, 1, cls.id & 0xFFFF, cls.id >> 16)
    crc = mavlink2.x25crc(head[1:] + payload)
    crc.accumulate(struct.pack("B", cls.crc_extra))
    packet = head + payload + struct.pack("<H", crc.crc)
    return mavlink2.MAVLink(None).decode(bytearray(packet))


def test_every_message_packs_to_pymavlinks_bytes():
    rng = random.Random(11)
    ours, theirs = Sink(), Sink()
    a = mavlink2.MAVLink(ours, srcSystem=3, srcComponent=1)
    b = mavlink2.MAVLink(theirs, srcSystem=3, srcComponent=1)
    classes = sorted(mavlink2.mavlink_map.values(), key=lambda c: c.id)
    assert len(classes) > 250
    sent = 0
    for cls in classes:
        for zero_tail in (0, 3, cls.unpacker.size):       # none cut, a few, all but one byte
            msg = random_message(cls, rng, zero_tail)
            wire.send(a, msg)
            b.send(msg)
            sent += 1
            assert ours.out[-1] == theirs.out[-1], (cls.msgname, zero_tail, ours.out[-1].hex(), theirs.out[-1].hex())
    assert (a.seq, a.total_packets_sent, a.total_bytes_sent) == (b.seq, b.total_packets_sent, b.total_bytes_sent)
    assert a.total_packets_sent == sent
    # and pymavlink's parser takes every one back, CRC and all
    rx = mavlink2.MAVLink(None)
    back = rx.parse_buffer(b"".join(ours.out)) or []
    assert [m.get_type() for m in back] == [m for c in classes for m in [c.msgname] * 3]


def test_mavlink1_and_signed_packets_are_pymavlinks():
    rng = random.Random(5)
    for setup in ("v1", "signed"):
        ours, theirs = Sink(), Sink()
        a = mavlink2.MAVLink(ours, srcSystem=1, srcComponent=1)
        b = mavlink2.MAVLink(theirs, srcSystem=1, srcComponent=1)
        if setup == "signed":
            for m in (a, b):
                m.signing.secret_key = bytes(range(32))
                m.signing.sign_outgoing = True
                m.signing.timestamp = 1000
        for cls in (mavlink2.MAVLink_heartbeat_message, mavlink2.MAVLink_attitude_message,
                    mavlink2.MAVLink_statustext_message, mavlink2.MAVLink_param_value_message):
            msg = random_message(cls, rng, 0)
            wire.send(a, msg, force_mavlink1=setup == "v1")
            b.send(msg, force_mavlink1=setup == "v1")
            assert ours.out[-1] == theirs.out[-1], (setup, cls.msgname)
            assert ours.out[-1][0] == (0xFE if setup == "v1" else 0xFD)
