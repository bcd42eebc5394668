# The compiled path only (setup.py; Cython reads this beside port.py, which stays plain Python): the CAN port as
# an extension type on the device handle's, so that every frame's send, classification, ordering and accounting
# reads the port's state (and the medium's, an extension type too) as C struct slots. Every attribute stays
# public and the port keeps an instance dict (what a test or a kind adds). The frames it stamps, classifies, orders
# and counts are hil's Frames (an extension type: their fields C struct slots).
import cython
from hil.exchange cimport DeviceHandle
from hil.drivers.can.medium cimport Medium
from hil.drivers.can.frame cimport Frame, as_frame, frame_of

cdef class CanPort(DeviceHandle):
    cdef dict __dict__
    cdef public object config, interface, run_mark, mark, _discard_mark, bus, _log_path, _log_formats
    cdef public object _counters_path, _warn, _now, _poll, outside, bitrate, data_bitrate
    cdef public object _confirming, _last_state, _seen_ns, _warned, _carried_fd_dropped, _state_notes, _recv_nowait
    cdef public Medium medium
    cdef public bint realtime, echoes, marked, carries, _discarding, _mirrored, _classic, _framed
    cdef public list _writers, warnings, state_changes
    cdef public dict stats
    cdef public set _own_ids

    @cython.locals(frame=Frame, medium=Medium, discard=cython.bint, own=cython.bint)
    cpdef _transmit(self, msg, t_ns)
    @cython.locals(frame=Frame)
    cpdef _classify(self, msg)
    @cython.locals(msg=Frame, medium=Medium, sender=str)
    cpdef _order(self, batch, t_ns)
    @cython.locals(msg=Frame, stats=dict, count_wire=cython.bint)
    cpdef _account(self, batch)

@cython.locals(text=str)
cdef bint _of_run(channel, str run_mark) except -1
