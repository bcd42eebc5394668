# The compiled path only (setup.py; Cython reads this beside bridge.py, which stays plain Python): the bridge as
# an extension type on Node, what its step reads C struct slots instead of instance-dict entries, and its
# outputs typed so that publishing a decoded signal is a C call.
import cython
from hil.node cimport Node, OutputPort

cdef class CanBridge(Node):
    cdef public object port, _next_stats, _stats_period, _load_from
    cdef public dict stats, _rx
    cdef public set _known
    cdef public list _tx
    cdef public OutputPort stats_out, bus_state_out

    @cython.locals(out=OutputPort)
    cpdef step(self, t_ns)
