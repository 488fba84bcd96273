"""MAVLink2 message signing on every link (pymavlink's per-instance ``MAVLinkSigning``).

The key is 32 bytes: a 64-hex-digit string, ``passphrase:TEXT`` (SHA-256 of TEXT, as MAVProxy's
``signing setup TEXT``), or a file holding 32 raw bytes or 64 hex digits. With a key every
outgoing packet is signed, and unsigned or badly signed input is dropped (counted as a
``signature`` rx error) on every channel but the first, except RADIO_STATUS / RADIO: ArduPilot's
``accept_unsigned_callback`` (GCS_Signing.cpp) always accepts MAVLINK_COMM_0, "assumed to be
secure" (USB on a flight controller). Here channel 0 is the first ``--master`` endpoint, by
default the TCP listener on 127.0.0.1:5760, so only a local process can use it unsigned.
``require_signing`` drops unsigned input on channel 0 as well.

SETUP_SIGNING (protocols/setup_signing.py) installs a new key on all links (all zeros = signing
off) and saves it as ``<state_dir>/signing.key`` like ArduPilot's storage. It is obeyed when
it comes on channel 0 or is itself signed with the current key; an unsigned one from any other
link is refused (counted in ``setup_refused``), so no network client can switch signing off.
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

from quad_sitl.errors import InputError

KEY_FILE = "signing.key"
EPOCH_2015 = 1420070400
# Accepted unsigned even when signing is required (GCS_Signing.cpp accept_unsigned_callback).
UNSIGNED_OK = frozenset({109, 166})   # RADIO_STATUS, RADIO
TRUSTED_CHANNEL = 0                   # MAVLINK_COMM_0: the first --master endpoint (local TCP)


def signing_timestamp_now() -> int:
    """MAVLink signing time: 10 us units since 2015-01-01 (wall clock; signing is not sim state)."""
    return int(max(time.time() - EPOCH_2015, 0) * 100_000)


def _key_from_text(text: str, where: str) -> bytes:
    t = text.strip()
    if t.lower().startswith("passphrase:"):
        return hashlib.sha256(t[len("passphrase:"):].encode()).digest()
    try:
        key = bytes.fromhex(t)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise InputError(where, None, t[:20] + ("..." if len(t) > 20 else ""),
                         "a signing key: 64 hex digits, passphrase:TEXT, or a file of 32 raw bytes")
    return key


def load_key(source) -> bytes | None:
    """32-byte key from bytes, a hex/passphrase string, or a file path; InputError naming the file."""
    if source is None:
        return None
    if isinstance(source, (bytes, bytearray)) and len(source) == 32:
        return bytes(source)
    s = str(source)
    path = Path(s)
    if len(s) != 64 and not s.lower().startswith("passphrase:"):
        try:
            data = path.read_bytes()
        except OSError as e:
            raise InputError(s, None, s, f"a readable signing key file ({e.strerror or e})") from None
        if len(data) == 32:
            return data
        try:
            return _key_from_text(data.decode("ascii"), s)
        except UnicodeDecodeError:
            raise InputError(s, None, f"{len(data)} bytes", "32 raw bytes or 64 hex digits") from None
    return _key_from_text(s, "--signing-key")


class Signing:
    """Signing state shared by all links of one server."""

    def __init__(self, server, key=None, require: bool = False):
        self.server = server
        self.key = load_key(key)
        self.require = bool(require)
        if self.require and self.key is None:
            raise InputError("--require-signing", None, None, "a signing key (--signing-key FILE)")
        self.rejected = 0       # unsigned/badly signed packets dropped
        self.setup_refused = 0  # SETUP_SIGNING ignored (unsigned, not on the trusted channel)

    def allow_unsigned(self, channel: int, msg_id: int) -> bool:
        """With a key: unsigned input only on the trusted channel (unless required), or RADIO_STATUS."""
        return msg_id in UNSIGNED_OK or (channel == TRUSTED_CHANNEL and not self.require)

    def may_setup(self, link, msg) -> bool:
        """SETUP_SIGNING is obeyed on the trusted channel, or when signed with the current key."""
        return link.channel == TRUSTED_CHANNEL or (self.key is not None and msg.get_signed())

    def setup_link(self, link) -> None:
        s = link.mav.signing
        if self.key is None:
            s.secret_key, s.sign_outgoing, s.allow_unsigned_callback = None, False, None
            return
        s.secret_key = self.key
        s.sign_outgoing = True
        s.link_id = link.channel & 0xFF
        channel = link.channel
        s.allow_unsigned_callback = lambda mav, msg_id: self.allow_unsigned(channel, msg_id)
        s.timestamp = max(s.timestamp, signing_timestamp_now())

    def refresh(self, link) -> None:
        """Keep the outgoing timestamp near real time so new GCS streams accept us."""
        s = link.mav.signing
        if s.sign_outgoing:
            now = signing_timestamp_now()
            if now > s.timestamp:
                s.timestamp = now

    def set_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        self.key = key if key and any(key) else None
        if self.key is None:
            self.require = False
        for link in self.server.links:
            self.setup_link(link)
            if initial_timestamp:
                link.mav.signing.timestamp = max(link.mav.signing.timestamp, int(initial_timestamp))
        self._persist()

    def _persist(self) -> None:
        state_dir = getattr(self.server, "state_dir", None)
        if state_dir is None:
            return
        path = Path(state_dir) / KEY_FILE
        try:
            if self.key is None:
                path.unlink(missing_ok=True)
            else:
                tmp = path.with_suffix(".tmp")
                tmp.write_bytes(self.key)
                os.chmod(tmp, 0o600)
                os.replace(tmp, path)
        except OSError:
            pass
