"""SETUP_SIGNING: install a new signing key on every link (all zeros = signing off).

Obeyed only on the trusted channel (channel 0, the local TCP master) or when the message is
itself signed with the current key (see quad_sitl.link.signing); the key is saved there too.
"""

from __future__ import annotations

from quad_sitl.link.protocols.base import Protocol


class SetupSigning(Protocol):
    name = "signing"
    handles = ("SETUP_SIGNING",)

    def handle(self, link, msg) -> None:
        signing = self.server.signing
        if not signing.may_setup(link, msg):
            signing.setup_refused += 1
            return
        signing.set_key(bytes(msg.secret_key), msg.initial_timestamp)
