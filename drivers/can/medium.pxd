# The compiled path only (setup.py; Cython reads this beside medium.py, which stays plain Python): Medium as an
# extension type, so that its attributes are slots of a C struct instead of an instance dict (every frame reads
# a dozen of them, twice). Every attribute stays public; nothing may set others, nor patch the class. The frames
# it keeps are hil's Frames (an extension type too): ``add`` and the plain bus's ``advance`` read and stamp them
# as C struct slots. A pending frame is a C struct too (Pending: its times, order and priority C integers), and
# the queues are lists of them kept in order by C comparisons.
import cython
from hil.drivers.can.frame cimport Frame, as_frame
from hil.drivers.can.wire cimport classic_stuff

cdef class Pending:
    cdef public long long t_send, seq, prio, ns
    cdef public object sender, msg, bits

@cython.locals(e=Pending)
cdef Pending _pending(long long t_send, long long seq, sender, long long prio, msg, bits, long long ns)
cdef bint _wins(Pending x, Pending y) except -1
@cython.locals(i=cython.Py_ssize_t)
cdef _contend(list ready, Pending e)
@cython.locals(n=cython.Py_ssize_t, e=Pending)
cdef _contend_arrived(list incoming, list ready, long long a)
@cython.locals(i=cython.Py_ssize_t, last=Pending)
cdef _arrive(list incoming, Pending e)

cdef class Medium:
    cdef public object me, data_bitrate, rng, confirms, can_fail, advance
    cdef public long long bitrate, _seq, _free_at, _delivered, _busy, _last_end, _queued_max
    cdef public list faults, _incoming, _ready, _deliver, changes, done, lost, _babblers, _bit_errors
    cdef public dict nodes, _not_before, _bus_off, _discard_before, _wire, stats, _babble_msgs
    cdef public set _discarding

    @cython.locals(frame=Frame, prio=cython.longlong, ns=cython.longlong, total=cython.longlong)
    cpdef add(self, msg, sender, long long t_ns, bint discard=*)
    @cython.locals(msg=Frame, e=Pending, incoming=list, ready=list, deliver=list, stats=dict, out=list,
                   a=cython.longlong, ns=cython.longlong, end=cython.longlong)
    cpdef _advance_plain(self, long long t_ns)
    cpdef _ns(self, bits)
