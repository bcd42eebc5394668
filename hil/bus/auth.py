"""A run's secret: the processes of a run know each other by it.

Two uses of one random secret, made when a multi-process run starts and handed to its node processes in a
file only its owner can read (never on a command line, which every local user can list):

- **Transport:** Zenoh user/password authentication (``transport/auth/usrpwd``). The runner's router
  refuses a session that does not present it, so a stray or hostile local process cannot even connect.
- **Frames:** every framework frame (acknowledgements with their samples, go/stop/abort, status) carries
  a MAC of its key and payload in the Zenoh attachment (keyed BLAKE2b, RFC 7693: ~2x cheaper here than
  HMAC-SHA256, a few microseconds a frame). A receiver drops and counts a frame whose
  tag does not verify — what another process on a shared router (authorised there, but not part of this
  run) might publish into ``hil/<run>/...``.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from dataclasses import dataclass
from typing import Any

#: A run's secret, in its output folder (a Zenoh user/password dictionary file, mode 0600; removed at the end).
SECRET_FILE = "bus.secret"
#: The Zenoh configuration paths of user/password authentication.
USRPWD = "transport/auth/usrpwd"
_TAG = 32  # bytes of a frame's tag


@dataclass(frozen=True)
class RunSecret:
    user: str
    password: str

    @classmethod
    def new(cls) -> "RunSecret":
        return cls("hil", secrets.token_urlsafe(32))

    def write(self, path: str) -> None:
        """As a Zenoh dictionary file (``user:password``), readable by its owner only."""
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o600)
        os.fchmod(fd, 0o600)  # also when the file was there before
        with os.fdopen(fd, "w") as f:
            f.write(f"{self.user}:{self.password}\n")

    @classmethod
    def read(cls, path: str) -> "RunSecret":
        with open(path) as f:
            user, sep, password = f.readline().strip().partition(":")
        if not (sep and user and password):
            raise ValueError(f"{path}: not a run secret (expected one line user:password)")
        return cls(user, password)

    def client(self) -> dict[str, Any]:
        """Zenoh settings that present this secret when connecting."""
        return {f"{USRPWD}/user": self.user, f"{USRPWD}/password": self.password}

    @property
    def _key(self) -> bytes:
        return hashlib.sha256(b"hil frame key\0" + self.password.encode()).digest()

    def signer(self) -> "FrameSigner":
        return FrameSigner(self._key)


def configures_auth(extra: dict[str, Any]) -> bool:
    """Whether a scenario's own Zenoh settings already authenticate sessions (then they apply, unchanged)."""
    return any(path.startswith(USRPWD) for path in extra)


class FrameSigner:
    """Tags and checks framework frames: ``tag(key, payload)`` goes in the attachment."""

    __slots__ = ("_key",)

    def __init__(self, key: bytes):
        self._key = key

    def tag(self, key_expr: str, payload: bytes) -> bytes:
        return hashlib.blake2b(key_expr.encode() + b"\0" + payload, key=self._key, digest_size=_TAG).digest()

    def verify(self, key_expr: str, payload: bytes, attachment: bytes | None) -> bool:
        return (attachment is not None and len(attachment) == _TAG
                and hmac.compare_digest(attachment, self.tag(key_expr, payload)))
