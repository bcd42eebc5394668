# The compiled path only (setup.py; Cython reads this beside bridge.py, which stays plain Python): the bridge as
# an extension type on Node, what its step reads C struct slots instead of instance-dict entries, and its
# outputs typed so that publishing a decoded signal is a C call; its frames, messages, inputs and codecs typed
# too, so that their fields are C reads and encoding and decoding C calls.
import cython
from hil.drivers.can.codec cimport Codec
from hil.drivers.can.frame cimport Frame
from hil.node cimport InputPort, Node, OutputPort

cdef class _Tx:
    cdef public object message
    cdef public list signals
    cdef public Codec codec
    cdef public Frame frame


cdef class _Rx:
    cdef public object message, length
    cdef public dict ports
    cdef public Codec codec
    cdef public OutputPort stamp


cdef class CanBridge(Node):
    cdef public object port, _next_stats, _stats_period, _load_from
    cdef public dict stats, _rx
    cdef public set _known
    cdef public list _tx
    cdef public OutputPort stats_out, bus_state_out

    @cython.locals(out=OutputPort, frame=Frame, entry=_Rx, tx=_Tx)
    cpdef step(self, t_ns)
    @cython.locals(port=InputPort, codec=Codec, frame=Frame)
    cpdef _send(self, _Tx tx, t_ns)
