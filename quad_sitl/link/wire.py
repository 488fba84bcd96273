"""MAVLink2 packing of pymavlink dialect messages in one step per message: the bytes of
``msg.pack(mav)`` and the bookkeeping of ``mav.send`` (seq, counters), without pymavlink's
per-packet header object, bytearray copies and CRC object.

Each message class's payload is packed with the class's own ``struct.Struct`` (``unpacker``) over
its wire-ordered fields (``ordered_fieldnames``, arrays expanded, char arrays as their raw bytes),
then trailing zeros are cut as MAVLink2 does, and the header and the CRC (pymavlink's
``mcrf4xx``, seeded with the class's ``crc_extra``) are added. Whatever this does not cover goes
through pymavlink itself: MAVLink1, signing, a send callback, a class with a single char
field, a pymavlink without the fast CRC. tests/test_link_wire.py checks the bytes are
pymavlink's for every message of the dialect.
"""

from __future__ import annotations

import struct
from operator import attrgetter

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_MCRF4XX = getattr(mavlink2, "mcrf4xx", None)
_FAST = _MCRF4XX is not None and float(mavlink2.WIRE_PROTOCOL_VERSION) == 2.0
_specs: dict = {}       # message class -> (values getter, array lengths or None, struct, crc_extra, id)


def _spec(cls):
    """How to pack ``cls`` (None: leave it to pymavlink)."""
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    attrs, counts = [], []
    for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):
        if types[name] == "char":
            if not n:
                return None
            attrs.append(f"_{name}_raw")
            counts.append(0)
        else:
            attrs.append(name)
            counts.append(n)
    getter = attrgetter(*attrs) if len(attrs) > 1 else (lambda m, g=attrgetter(attrs[0]): (g(m),))
    return getter, (counts if any(counts) else None), cls.unpacker, bytes((cls.crc_extra,)), cls.id


def _payload(spec, msg) -> bytes:
    getter, counts, packer = spec[0], spec[1], spec[2]
    values = getter(msg)
    if counts is None:
        return packer.pack(*values)
    flat = []
    for v, n in zip(values, counts):
        if n:
            flat.extend(v[i] for i in range(n))
        else:
            flat.append(v)
    return packer.pack(*flat)


def send(mav, msg, force_mavlink1: bool = False) -> None:
    """``mav.send(msg, force_mavlink1)``, in one step when it is plain MAVLink2."""
    cls = type(msg)
    spec = _specs.get(cls, False)
    if spec is False:
        spec = _specs[cls] = _spec(cls) if _FAST else None
    if spec is None or force_mavlink1 or mav.signing.sign_outgoing or mav.send_callback is not None:
        mav.send(msg, force_mavlink1=force_mavlink1)
        return
    payload = _payload(spec, msg).rstrip(b"\0") or b"\0"    # MAVLink2 cuts trailing zeros, keeps one byte
    mid = spec[4]
    head = _HEADER.pack(253, len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, mid & 0xFFFF, mid >> 16)
    body = head[1:] + payload
    buf = head[:1] + body + _CRC.pack(_MCRF4XX(spec[3], _MCRF4XX(body, 0xFFFF)))
    mav.file.write(buf)
    mav.seq = (mav.seq + 1) % 256
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(buf)
