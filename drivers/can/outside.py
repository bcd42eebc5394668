"""Frames from outside the run on one CAN port: counted, noted once per ID, and restamped when their stamps do
not advance (the policy :class:`hil.drivers.can.port.CanPort` applies to outside peers; see its module).

A frame without the run's mark comes from a process outside the run. In virtual time it is kept out of the
exchange (it has no place in simulated time) with a note; in real time it is delivered, and a note says when
the node itself sends that ID too (two senders of one ID). An unmarked frame whose timestamp does not advance
past the previous one of its ID gets its arrival time, for that ID from then on (``restamped``).
"""

from __future__ import annotations

from collections.abc import Callable

import can

#: The kinds of outside traffic a port warns about once each (at close, with the number of IDs; every ID has
#: its own line in the node's log): the text after the device, ``{ids}`` the IDs, ``{node}`` the port's node.
NOTES = {
    "kept_out": "frames with {ids} come from a sender outside the run -- kept out of the virtual-time exchange "
                "(they have no place in simulated time; run in real time to talk to an outside peer)",
    "two_senders": "{ids} sent by node {node!r} and by a sender outside the run (two senders of one ID)",
    "restamped": "timestamps of {ids} do not advance (python-can leaves them at 0 unless the sender sets them) "
                 "-- using the arrival time instead",
}
#: How many IDs a summary names.
NAMED_IDS = 5


def frame_key(msg: can.Message) -> int:
    """A frame's ID as one number: arbitration ID | (extended << 29)."""
    return msg.arbitration_id | (msg.is_extended_id << 29)


class OutsideTraffic:
    """One port's record of outside frames. ``stats`` is the port's counters (``outside``, ``restamped``),
    ``own_ids`` the keys the port sent, ``now()`` the node's time in ns (an arrival time)."""

    def __init__(self, device: str, owner: str, stats: dict[str, int], own_ids: set[int],
                 now: Callable[[], int] | None):
        self.device, self.owner, self.stats, self.own_ids, self.now = device, owner, stats, own_ids, now
        self.notes: list[str] = []  # per-ID lines for the node's log only (the recording)
        self._noted: dict[str, list[int]] = {}  # kind -> the IDs noted, for one summary line each at close
        self._ids: set[int] = set()  # keys already noted
        self._stamps: dict[int, float] = {}  # key -> last timestamp of an unmarked frame
        self._restamp: set[int] = set()  # keys whose stamps did not advance: arrival time from then on
        self.rx_times: dict[int, float] = {}  # id(frame) -> its kernel receive time (real time, this batch)
        self._rx_offset: float | None = None  # kernel time - node time, fixed at the first restamped batch

    def frame(self, msg: can.Message, *, kept_out: bool) -> None:
        """A frame from outside the run: counted; a note once per ID when it is kept out (virtual time) or when
        this node sends that ID too (two senders of one ID, which a CAN bus forbids)."""
        self.stats["outside"] += 1
        key = frame_key(msg)
        if key in self._ids:
            return
        name = f"CAN device {self.device!r}: "
        if kept_out:
            self._ids.add(key)
            self._note("kept_out", msg.arbitration_id, name + f"frames with ID 0x{msg.arbitration_id:X} come from a "
                       "sender outside the run -- kept out of the virtual-time exchange")
        elif key in self.own_ids:
            self._ids.add(key)
            self._note("two_senders", msg.arbitration_id, name + f"ID 0x{msg.arbitration_id:X} is sent by node "
                       f"{self.owner or '?'!r} and by a sender outside the run (two senders of one ID)")

    def stamp(self, msg: can.Message) -> None:
        """An unmarked frame's timestamp must advance per ID; if it does not, that ID gets arrival times."""
        key = frame_key(msg)
        if key not in self._restamp:
            last = self._stamps.get(key)
            self._stamps[key] = msg.timestamp
            if last is None or msg.timestamp > last:
                return
            self._restamp.add(key)
            self._note("restamped", msg.arbitration_id,
                       f"CAN device {self.device!r}: timestamps of ID 0x{msg.arbitration_id:X} do not advance "
                       f"({last:g} s, then {msg.timestamp:g} s) -- using the arrival time instead")
        rx = self.rx_times.get(id(msg))
        if rx is not None and self.now is not None:  # the kernel's receive time, on the node's clock
            if self._rx_offset is None:  # fixed once: the newest frame of the first such batch is "now"
                self._rx_offset = max(self.rx_times.values()) - self.now() / 1e9
            msg.timestamp = rx - self._rx_offset
        elif self.now is not None:
            msg.timestamp = self.now() / 1e9
        self.stats["restamped"] += 1

    def _note(self, kind: str, arbitration_id: int, detail: str) -> None:
        """An ID of a kind of outside traffic (:data:`NOTES`): its line goes to the node's log, the kind gets one
        warning at close, with the count (a bus full of foreign IDs must not flood the console and report)."""
        self._noted.setdefault(kind, []).append(arbitration_id)
        self.notes.append(detail)

    def summaries(self) -> list[str]:
        """One warning per kind of outside traffic noted: how many IDs, the first few by name."""
        out = []
        for kind, ids in self._noted.items():
            named = ", ".join(f"0x{i:X}" for i in ids[:NAMED_IDS]) + (", ..." if len(ids) > NAMED_IDS else "")
            what = f"ID {named}" if len(ids) == 1 else f"{len(ids)} IDs ({named})"
            out.append(f"CAN device {self.device!r}: " + NOTES[kind].format(ids=what, node=self.owner or "?")
                       + (f"; each ID is in the log of node {self.owner!r}" if len(ids) > 1 and self.owner else ""))
        return out
