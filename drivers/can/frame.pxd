# The compiled path only (setup.py; Cython reads this beside frame.py, which stays plain Python): hil's CAN frame as
# an extension type, its fields C struct slots that the bus, the medium and the port (which cimport it) read and
# write directly. Every field stays public (a node reads them by name, as a can.Message's); the flags are C ints
# read back as bools, as can.Message's are.
import cython

cdef class Frame:
    cdef public object timestamp, arbitration_id, channel, dlc, data
    cdef public bint is_extended_id, is_remote_frame, is_error_frame, is_fd, is_rx, bitrate_switch
    cdef public bint error_state_indicator

@cython.locals(f=Frame)
cpdef Frame copy_frame(Frame src, timestamp, channel, bint is_rx)
@cython.locals(f=Frame, remote=cython.bint)
cpdef Frame frame_of(msg, timestamp, channel, bint is_rx)
cpdef Frame as_frame(msg)
