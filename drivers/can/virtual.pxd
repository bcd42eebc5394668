# The compiled path only (setup.py; Cython reads this beside virtual.py, which stays plain Python): the send's copies
# made from the sender's frame as a typed hil Frame (its fields C struct slots, the copy a C call).
import cython
from hil.drivers.can.frame cimport Frame, copy_frame

@cython.locals(own=cython.bint)
cpdef bint _put_copies(list queues, own_queue, bint own_too, Frame src, timestamp, channel, timeout)
