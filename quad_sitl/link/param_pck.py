"""``@PARAM/param.pck``: the whole parameter table in one packed file, as ArduPilot serves it over MAVFTP.

Format (ArduPilot ``libraries/AP_Filesystem/AP_Filesystem_Param.cpp``), little-endian::

    header:    uint16 magic (0x671b, or 0x671c when defaults are included), uint16 num_params,
               uint16 total_params
    per param: uint8 type:4 (1 INT8, 2 INT16, 3 INT32, 4 FLOAT) | flags:4 (bit 0: a default follows)
               uint8 common_len:4 (name bytes shared with the previous name) | (name_len - 1):4
               name[name_len]          the part of the name not shared with the previous one
               value[type size]        raw storage bytes
               [default[type size]]    only with withdefaults=1 and value != default
    zero bytes between entries are padding; readers skip them.

Params come in table order (ArduPilot walks ``AP_Param`` order, not sorted). Padding keeps every
multi-byte field inside one read block of ``block_size`` bytes (the first read size on the open
file). ArduPilot checks only the last field of an entry; we check the value too, which costs a
few more pad bytes with defaults and decodes identically.

The encoder works on a snapshot: one call renders the file, so a re-read block is always
byte-identical. ``decode`` is a strict reader for tests and tools; ``parse_upload`` reads what a
GCS writes to param.pck (``param ftpload``) under ArduPilot's upload rules.
"""

from __future__ import annotations

import struct
from typing import Iterable, NamedTuple

from mavlink_defs.params import PCK_TYPE, SIZE
from quad_sitl.params.store import float32

MAGIC = 0x671B
MAGIC_DEFAULTS = 0x671C
HEADER = struct.Struct("<HHH")
DEFAULT_BLOCK = 239  # MAVFTP payload data size: the read size of a burst with size 0
EST_ENTRY_BYTES = 12  # ArduPilot's stat() size estimate per param

_FMT = {"INT8": "<b", "INT16": "<h", "INT32": "<i", "FLOAT": "<f"}
_TYPE_BY_CODE = {code: name for name, code in PCK_TYPE.items()}


class Entry(NamedTuple):
    name: str
    type: str          # 'INT8' | 'INT16' | 'INT32' | 'FLOAT'
    value: float
    default: float | None  # None when the file carries no default for it


class Decoded(NamedTuple):
    with_defaults: bool
    num_params: int
    total_params: int
    entries: list[Entry]


class Options(NamedTuple):
    start: int = 0
    count: int = 0          # 0 = to the end
    with_defaults: bool = False


def parse_options(query: str) -> Options:
    """``start=N&count=C&withdefaults=0|1`` (the part after '?'); ValueError on a bad value.

    ArduPilot's rules: start and count < 65535, withdefaults 0 or 1, unknown keys ignored.
    """
    start, count, defaults = 0, 0, False
    for part in filter(None, query.split("&")):
        key, _, text = part.partition("=")
        if key not in ("start", "count", "withdefaults"):
            continue
        if not text.isdigit():
            raise ValueError(f"param.pck option {key}={text!r}: expected a non-negative integer")
        v = int(text)
        if key == "withdefaults":
            if v > 1:
                raise ValueError(f"param.pck option withdefaults={v}: expected 0 or 1")
            defaults = v == 1
        elif v >= 0xFFFF:
            raise ValueError(f"param.pck option {key}={v}: expected < 65535")
        elif key == "start":
            start = v
        else:
            count = v
    return Options(start, count, defaults)


def store_entries(store, start: int = 0, count: int = 0) -> list[Entry]:
    """The store's params from index ``start`` (``count`` of them, 0 = all) with their defaults."""
    rows = list(store.with_defaults())
    if count:
        rows = rows[start:start + count]
    else:
        rows = rows[start:]
    return [Entry(name, store.spec(name).type, value, default) for name, value, default in rows]


def _raw(type_name: str, v: float) -> bytes:
    if type_name == "FLOAT":
        return struct.pack("<f", float32(v))
    return struct.pack(_FMT[type_name], int(v))


def _straddles(start: int, length: int, block: int) -> bool:
    return length > 1 and start // block != (start + length - 1) // block


def encode(entries: Iterable[Entry], total_params: int, *, with_defaults: bool = False,
           block_size: int = DEFAULT_BLOCK) -> bytes:
    """Render param.pck. ``total_params`` is the full table size (header field 3)."""
    if block_size < 1:
        raise ValueError("block_size must be >= 1")
    entries = list(entries)
    out = bytearray(HEADER.pack(MAGIC_DEFAULTS if with_defaults else MAGIC, len(entries), total_params))
    last = b""
    for e in entries:
        name = e.name.encode("ascii")
        if not 1 <= len(name) <= 16:
            raise ValueError(f"param.pck: name {e.name!r} must be 1..16 characters")
        common = 0
        limit = min(len(name), len(last), 15)
        while common < limit and name[common] == last[common]:
            common += 1
        if common == len(name):   # a name that is a prefix of the previous one: send >= 1 byte
            common -= 1
        suffix = name[common:]
        tlen = SIZE[e.type]
        value = _raw(e.type, e.value)
        add_default = (with_defaults and e.default is not None
                       and float32(e.value) != float32(e.default))
        head = 2 + len(suffix)
        # smallest pad that keeps the value (and the default) inside one block
        pad = 0
        for p in range(block_size):
            at = len(out) + p + head
            if not _straddles(at, tlen, block_size) and not (
                    add_default and _straddles(at + tlen, tlen, block_size)):
                pad = p
                break
        out += bytes(pad)
        out.append(PCK_TYPE[e.type] | (0x10 if add_default else 0))
        out.append(common | ((len(suffix) - 1) << 4))
        out += suffix
        out += value
        if add_default:
            out += _raw(e.type, e.default)
        last = name
    return bytes(out)


def encode_store(store, options: Options = Options(), block_size: int = DEFAULT_BLOCK) -> bytes:
    """param.pck for a ParamStore; ValueError when ``start`` is past the end (ArduPilot: EINVAL)."""
    total = store.count
    if options.start >= total:
        raise ValueError(f"param.pck start={options.start}: only {total} parameters")
    return encode(store_entries(store, options.start, options.count), total,
                  with_defaults=options.with_defaults, block_size=block_size)


def size_estimate(store) -> int:
    """What ArduPilot's stat() reports (and OpenFileRO acks) before the file is rendered."""
    return store.count * EST_ENTRY_BYTES


def _read_entries(data: bytes, pos: int, n: int | None, with_defaults: bool, allow_pad: bool,
                  allow_flags: bool) -> tuple[list[Entry], int]:
    entries: list[Entry] = []
    last = b""
    while n is None or len(entries) < n:
        if allow_pad:
            while pos < len(data) and data[pos] == 0:
                pos += 1
        if pos >= len(data):
            if n is None:
                break
            raise ValueError(f"param.pck: truncated after {len(entries)} of {n} params")
        if pos + 2 > len(data):
            raise ValueError(f"param.pck: truncated entry at byte {pos}")
        code, lens = data[pos], data[pos + 1]
        type_name = _TYPE_BY_CODE.get(code & 0x0F)
        if type_name is None:
            raise ValueError(f"param.pck: bad type {code & 0x0F} at byte {pos}")
        flags = code >> 4
        if flags and not allow_flags:
            raise ValueError(f"param.pck: flags {flags} not allowed at byte {pos}")
        has_default = with_defaults and bool(flags & 1)
        common, name_len = lens & 0x0F, (lens >> 4) + 1
        if common > len(last) or common + name_len > 16:
            raise ValueError(f"param.pck: bad name lengths at byte {pos}")
        tlen = SIZE[type_name]
        end = pos + 2 + name_len + tlen * (2 if has_default else 1)
        if end > len(data):
            raise ValueError(f"param.pck: truncated entry at byte {pos}")
        name = last[:common] + data[pos + 2:pos + 2 + name_len]
        vpos = pos + 2 + name_len
        (value,) = struct.unpack_from(_FMT[type_name], data, vpos)
        default = struct.unpack_from(_FMT[type_name], data, vpos + tlen)[0] if has_default else (
            value if with_defaults else None)
        entries.append(Entry(name.decode("ascii"), type_name, value, default))
        last = name
        pos = end
    return entries, pos


def decode(data: bytes) -> Decoded:
    """Strict reader: ValueError on bad magic, type, lengths or a param count != num_params."""
    if len(data) < HEADER.size:
        raise ValueError("param.pck: shorter than its 6-byte header")
    magic, num, total = HEADER.unpack_from(data)
    if magic not in (MAGIC, MAGIC_DEFAULTS):
        raise ValueError(f"param.pck: bad magic 0x{magic:04x}")
    with_defaults = magic == MAGIC_DEFAULTS
    entries, _ = _read_entries(data, HEADER.size, None, with_defaults, allow_pad=True, allow_flags=True)
    if len(entries) != num:
        raise ValueError(f"param.pck: {len(entries)} params, header says {num}")
    return Decoded(with_defaults, num, total, entries)


def parse_upload(data: bytes) -> list[tuple[str, str, float]]:
    """(name, type, value) from an uploaded param.pck, by ArduPilot's ``param_upload_parse`` rules:
    magic 0x671b, total_params = file length, no flags, no padding. ValueError otherwise."""
    if len(data) < HEADER.size:
        raise ValueError("param.pck upload: shorter than its 6-byte header")
    magic, num, total = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ValueError(f"param.pck upload: magic 0x{magic:04x}, expected 0x{MAGIC:04x}")
    if total != len(data):
        raise ValueError(f"param.pck upload: header length {total} != {len(data)} bytes received")
    entries, _ = _read_entries(data, HEADER.size, num, False, allow_pad=False, allow_flags=False)
    return [(e.name, e.type, e.value) for e in entries]
