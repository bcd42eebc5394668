"""Time: integer nanoseconds, a virtual (lockstep) and a real-time clock behind one node API."""

from hil.time.duration import Duration, format_ns, to_ns

__all__ = ["Duration", "format_ns", "to_ns"]
