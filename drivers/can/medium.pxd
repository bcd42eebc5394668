# The compiled path only (setup.py; Cython reads this beside medium.py, which stays plain Python): Medium as an
# extension type, so that its attributes are slots of a C struct instead of an instance dict (every frame reads
# a dozen of them, twice). Every attribute stays public; nothing may set others, nor patch the class. The frames
# it keeps are hil's Frames (an extension type too): ``add`` and the plain bus's ``advance`` read and stamp them
# as C struct slots.
import cython
from hil.drivers.can.frame cimport Frame, as_frame

cdef class Medium:
    cdef public object me, bitrate, data_bitrate, rng, confirms, can_fail, advance
    cdef public object _seq, _free_at, _delivered, _busy, _last_end
    cdef public list faults, _incoming, _ready, _deliver, changes, done, lost, _babblers, _bit_errors
    cdef public dict nodes, _not_before, _bus_off, _discard_before, _wire, stats, _babble_msgs, _classic_bits
    cdef public set _discarding

    @cython.locals(frame=Frame)
    cpdef add(self, msg, sender, t_ns, discard=*)
    @cython.locals(msg=Frame, incoming=list, ready=list, deliver=list, stats=dict, wire=dict, out=list)
    cpdef _advance_plain(self, t_ns)
