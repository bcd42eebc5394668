# The compiled path only (setup.py; Cython reads this beside logs.py, which stays plain Python): a candump line of
# hil's Frame (an extension type: its fields C struct slots) and its time in C integers.
import cython
from hil.drivers.can.frame cimport Frame, as_frame

@cython.locals(key=tuple, prefix=str)
cpdef str _data_line(dict prefixes, Frame msg, double stamp)
@cython.locals(units=cython.longlong, low=cython.longlong, us=cython.longlong, rest=cython.longlong)
cpdef str candump_time(double stamp)
