# The compiled path only (setup.py; Cython reads this beside encoder.py, which stays plain Python): the speed
# estimator as an extension type on Node, its ports and state C struct slots instead of instance-dict entries,
# its angle and speed C doubles (the same operations in the same order) and its measurements a C call.
import cython
from hil.node cimport InputPort, Node, OutputPort

cdef class EncoderSpeed(Node):
    cdef public InputPort count, stamp
    cdef public OutputPort angle_out, speed_out
    cdef public object _raw, _unwrapped, _t_prev
    cdef public double _tau_s, _angle_prev, angle, speed
    cdef public list _counts
    cdef public dict _stamps

    @cython.locals(counts=list, stamps=list)
    cpdef list _measurements(self)
    @cython.locals(dt=cython.double, raw_speed=cython.double)
    cpdef step(self, t_ns)
