"""``hil replay RUN --live``: a recording served over the Foxglove WebSocket protocol with playback control.

The server advertises every channel of the recording (its schema and metadata as recorded) and the
recording's time range, so Foxglove shows its own player: play, pause, seek and speed reach this process as
playback-control requests and it answers with the playback state. Messages go out at their log time
(simulated time) scaled by the speed, with the server's time broadcast beside them. It starts paused at the
first message and serves until interrupted (Ctrl-C).
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass

import foxglove
from foxglove.websocket import PlaybackCommand, PlaybackState, PlaybackStatus
from mcap.reader import make_reader

from hil.record.live import LiveError, LiveServer
from hil.record.reader import iter_messages

#: Wall seconds between two time broadcasts while playing (the app's clock between messages).
TIME_EVERY_S = 0.05


@dataclass
class _Channels:
    channels: dict[str, foxglove.Channel]
    start_ns: int
    end_ns: int


def _open_channels(path: str, ctx: foxglove.Context) -> _Channels:
    """A channel on ``ctx`` for every channel of the recording, and its time range."""
    schemas: dict[str, foxglove.Schema] = {}
    channels: dict[str, foxglove.Channel] = {}
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        raise LiveError(f"{path} has no summary (cut short?): hil recover {path} rewrites it")
    for ch in summary.channels.values():
        sch = summary.schemas.get(ch.schema_id)
        fs = None
        if sch is not None:
            fs = schemas.get(sch.name) or schemas.setdefault(
                sch.name, foxglove.Schema(name=sch.name, encoding=sch.encoding, data=sch.data))
        channels[ch.topic] = foxglove.Channel(ch.topic, schema=fs, message_encoding=ch.message_encoding,
                                              metadata=dict(ch.metadata), context=ctx)
    first, last = summary.statistics.message_start_time, summary.statistics.message_end_time
    return _Channels(channels, first, last)


class Player:
    """The playback state machine: what the client asked for (under a lock), and the loop that honours it."""

    def __init__(self, path: str, channels: _Channels, speed: float):
        self.path, self.ch = path, channels
        self.speed = speed
        self.playing = False
        self.t_ns = channels.start_ns  # the playback position: the log time of the next message
        self._seek: int | None = channels.start_ns
        self._wake = threading.Condition()
        self.server: LiveServer | None = None
        self.sent = 0

    # -- the client's side (the SDK's thread) -----------------------------------------------------------
    def request(self, req) -> PlaybackState:
        with self._wake:
            self.playing = req.playback_command == PlaybackCommand.Play
            if req.playback_speed > 0:
                self.speed = float(req.playback_speed)
            seek = req.seek_time
            if seek is not None:
                self.t_ns = self._seek = min(max(int(seek), self.ch.start_ns), self.ch.end_ns)
            self._wake.notify_all()
            return self._state(did_seek=seek is not None, request_id=req.request_id)

    def _state(self, *, did_seek: bool = False, request_id: str | None = None, ended: bool = False) -> PlaybackState:
        status = PlaybackStatus.Ended if ended else PlaybackStatus.Playing if self.playing else PlaybackStatus.Paused
        return PlaybackState(status=status, current_time=self.t_ns, playback_speed=self.speed, did_seek=did_seek,
                             request_id=request_id)

    # -- the loop (the main thread) ---------------------------------------------------------------------
    def _messages(self, start_ns: int):
        with open(self.path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages(start_time=start_ns, log_time_order=True):
                yield channel.topic, message.log_time, message.data

    def run(self) -> None:
        """Play until interrupted: messages at their log time over the speed, honouring seeks and pauses."""
        server = self.server
        messages = None
        anchor = None  # (wall s, log time ns) the pace is measured from
        last_time = 0.0
        pending = None
        while True:
            with self._wake:
                if self._seek is not None:
                    messages, pending, anchor = self._messages(self._seek), None, None
                    self._seek = None
                if not self.playing:
                    anchor = None
                    self._wake.wait(0.2)
                    continue
                speed = self.speed
            if pending is None:
                pending = next(messages, None)
                if pending is None:  # the end: say so once, then wait for a seek
                    with self._wake:
                        self.playing = False
                        self.t_ns = self.ch.end_ns
                        server.server.broadcast_playback_state(self._state(ended=True))
                    continue
            topic, t_ns, data = pending
            now = time.monotonic()
            if anchor is None or anchor[2] != speed:
                anchor = (now, t_ns, speed)
            due = anchor[0] + (t_ns - anchor[1]) / 1e9 / speed
            if due > now:
                with self._wake:  # a request (pause, seek, speed) ends the wait early
                    self._wake.wait(min(due - now, TIME_EVERY_S))
                if time.monotonic() < due or self._seek is not None or not self.playing:
                    if now - last_time >= TIME_EVERY_S:
                        server.time(anchor[1] + int((time.monotonic() - anchor[0]) * speed * 1e9))
                        last_time = now
                    continue
            self.ch.channels[topic].log(data, log_time=t_ns)
            self.t_ns = t_ns
            self.sent += 1
            pending = None
            if now - last_time >= TIME_EVERY_S:
                server.time(t_ns)
                last_time = now


def serve_recording(path: str, address: str | None, *, speed: float, console) -> int:
    """Serve ``path`` (a recording or a run folder) until Ctrl-C; the exit code of ``hil replay``."""
    path = os.path.join(path, "recording.mcap") if os.path.isdir(path) else path
    if not os.path.exists(path):
        console.print(f"no recording at {path}", markup=False)
        return 2
    ctx = foxglove.Context()
    try:
        channels = _open_channels(path, ctx)
        player = Player(path, channels, speed)
        player.server = LiveServer(ctx, address, name=f"hil replay {path}",
                                   playback_range=(channels.start_ns, channels.end_ns), playback=player.request)
    except LiveError as exc:
        console.print(f"error: {exc}", markup=False, style="red")
        return 2
    console.print(f"live view: {player.server.url} serving {path} ({len(channels.channels)} channels, "
                  f"{(channels.end_ns - channels.start_ns) / 1e9:g} s), paused at the start; Ctrl-C ends it",
                  markup=False, soft_wrap=True)
    try:
        player.run()
    except KeyboardInterrupt:
        pass
    finally:
        player.server.close()
    console.print(f"{player.sent} messages served", markup=False)
    return 0
