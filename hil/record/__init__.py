"""MCAP recording and reading back."""

from hil.record.reader import RecordingSignals, iter_messages, read_samples
from hil.record.writer import Recorder

__all__ = ["Recorder", "RecordingSignals", "iter_messages", "read_samples"]
