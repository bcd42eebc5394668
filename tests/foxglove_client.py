"""A Foxglove WebSocket protocol client for the tests (python ``websockets``): what the Foxglove app does --
read the server info and the advertised channels, subscribe, decode the binary message-data frames, send
playback-control requests and read the playback state back."""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field

from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA, TIME, PLAYBACK_STATE = 1, 2, 5  # server binary opcodes
PLAYBACK_CONTROL = 3  # client binary opcode


@dataclass
class Message:
    topic: str
    log_time: int
    payload: dict


@dataclass
class FoxgloveClient:
    url: str
    server_info: dict = field(default_factory=dict)
    channels: dict[int, dict] = field(default_factory=dict)  # channel id -> its advertisement
    states: list[tuple] = field(default_factory=list)  # (status, current_time, speed, did_seek, request_id)
    times: list[int] = field(default_factory=list)

    def __post_init__(self):
        self.ws = connect(self.url, subprotocols=SUBPROTOCOLS, max_size=None, open_timeout=10)
        self._subs: dict[int, int] = {}  # subscription id -> channel id

    def close(self) -> None:
        self.ws.close()

    def handshake(self, timeout: float = 10.0, until_channels: int = 1) -> None:
        """Read the server info and advertisements until ``until_channels`` channels are known."""
        while not self.server_info or len(self.channels) < until_channels:
            self._handle(self.ws.recv(timeout=timeout))

    def topics(self) -> dict[str, dict]:
        return {c["topic"]: c for c in self.channels.values()}

    def subscribe_all(self) -> None:
        subs = []
        for cid in self.channels:
            sid = len(self._subs) + 1
            self._subs[sid] = cid
            subs.append({"id": sid, "channelId": cid})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def playback(self, play: bool, speed: float = 1.0, seek_ns: int | None = None, request_id: str = "r") -> None:
        rid = request_id.encode()
        self.ws.send(struct.pack("<BBfBQI", PLAYBACK_CONTROL, 0 if play else 1, speed, seek_ns is not None,
                                 seek_ns or 0, len(rid)) + rid)

    def receive(self, n: int | None = None, timeout: float = 10.0) -> list[Message]:
        """Up to ``n`` data messages (all until the server closes or ``timeout`` passes without a frame)."""
        out: list[Message] = []
        while n is None or len(out) < n:
            try:
                frame = self.ws.recv(timeout=timeout)
            except (TimeoutError, Exception) as exc:  # closed or quiet: what came is the answer
                if type(exc).__name__ in ("TimeoutError", "ConnectionClosedOK", "ConnectionClosedError"):
                    break
                raise
            msg = self._handle(frame)
            if msg is not None:
                out.append(msg)
        return out

    def _handle(self, frame) -> Message | None:
        if isinstance(frame, str):
            doc = json.loads(frame)
            if doc["op"] == "serverInfo":
                self.server_info = doc
            elif doc["op"] == "advertise":
                for ch in doc["channels"]:
                    self.channels[ch["id"]] = ch
            return None
        op = frame[0]
        if op == MESSAGE_DATA:
            sid, t = struct.unpack_from("<IQ", frame, 1)
            ch = self.channels[self._subs[sid]]
            return Message(ch["topic"], t, json.loads(frame[13:]))
        if op == TIME:
            self.times.append(struct.unpack_from("<Q", frame, 1)[0])
        elif op == PLAYBACK_STATE:
            status, t, speed, seek, n = struct.unpack_from("<BQfBI", frame, 1)
            self.states.append((status, t, speed, bool(seek), frame[19:19 + n].decode()))
        return None
