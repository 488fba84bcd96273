"""SETUP_SIGNING: install a new signing key on every link (all zeros = signing off).

When signing is required the message only gets here if it was itself signed with the current
key (pymavlink drops it otherwise). The key is saved by quad_sitl.link.signing.Signing.
"""

from __future__ import annotations

from quad_sitl.link.protocols.base import Protocol


class SetupSigning(Protocol):
    name = "signing"
    handles = ("SETUP_SIGNING",)

    def handle(self, link, msg) -> None:
        self.server.signing.set_key(bytes(msg.secret_key), msg.initial_timestamp)
