# The compiled path only (setup.py; Cython reads this beside watchdog.py, which stays plain Python): what
# ``arm``/``disarm`` change before and after every step of every node as C slots of an extension type, and the
# two as C methods the engine's loop calls directly. ``Watchdog`` stays a Python subclass (an instance dict: the
# benches stretch its patience by rebinding its ``__init__``). The watching thread reads the slots as before.
cdef class Armed:
    cdef public object _what, _t, _since, fired, _previous
    cdef public long long _calls

    cpdef arm(self, what, t_ns=*)
    cpdef disarm(self)
