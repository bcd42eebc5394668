"""``hil recover``: rewrite a recording cut short (a killed run) into a complete MCAP file, as the mcap CLI's
``recover`` does: every schema, channel and message of each chunk that was written completely, in file
order, then a summary, so that strict readers (which want the footer and summary) open it."""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass

from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import Writer


@dataclass
class Recovered:
    messages: int
    complete: bool  # the input already had its footer: nothing was lost


def recover(path: str, out: str | None = None) -> Recovered:
    """Rewrite ``path`` into ``out`` (default: ``path`` itself, through a temporary file)."""
    target = out or path
    tmp = f"{target}.recovering"
    complete, count = False, 0
    schemas: dict[int, int] = {}  # id in the input -> id in the output
    channels: dict[int, int] = {}
    with open(path, "rb") as src, open(tmp, "wb") as dst:
        writer: Writer | None = None
        try:
            for record in StreamReader(src, validate_crcs=True).records:
                if isinstance(record, Header):
                    writer = Writer(dst)
                    writer.start(profile=record.profile, library=record.library)
                elif isinstance(record, Footer):
                    complete = True
                elif writer is None:
                    break  # not an MCAP file from its first record
                elif isinstance(record, Schema) and record.id not in schemas:
                    schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                elif isinstance(record, Channel) and record.id not in channels:
                    channels[record.id] = writer.register_channel(record.topic, record.message_encoding,
                                                                  schemas.get(record.schema_id, 0),
                                                                  dict(record.metadata))
                elif isinstance(record, Message) and record.channel_id in channels:
                    writer.add_message(channels[record.channel_id], record.log_time, record.data,
                                       record.publish_time, record.sequence)
                    count += 1
        except (McapError, EOFError, ValueError, struct.error):
            pass  # the end of what was written completely
        if writer is not None:
            writer.finish()
    if writer is None:
        os.unlink(tmp)
        raise McapError(f"{path}: not an MCAP recording (no header)")
    os.replace(tmp, target)
    return Recovered(count, complete)
