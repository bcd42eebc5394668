# The compiled path only (setup.py; Cython reads this beside exchange.py, which stays plain Python): the device
# handle's base as an extension type, its per-step state in typed slots and ``sync``/``send`` C-level methods that
# the engine's host calls directly. Every attribute stays public; the class attributes a kind overrides (``noun``,
# ``echoes``, ``carries``, ``Packed``, ``BadPacket``) stay class attributes. A kind's handle (CanPort, the MAVLink
# ones, Datagrams) is a Python subclass, or an extension type declared beside its own module.
import cython
from hil.node cimport Exchange

cdef class DeviceHandle(Exchange):
    cdef public object owner, virtual, taken, _decode
    cdef public bint carrying, _synced
    cdef public list _batch, _early, _out, _delivered

    # (a kind's raw send, classification and order: C calls from send and sync, a Python kind's override still wins)
    cpdef _transmit(self, msg, t_ns)
    cpdef _classify(self, msg)
    cpdef _order(self, batch, t_ns)
    cpdef send(self, msg, t_ns)
    @cython.locals(batch=list, early=list)
    cpdef sync(self, others_sent, timeout_s, t_ns=*)
