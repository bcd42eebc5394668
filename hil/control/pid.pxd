# The compiled path only (setup.py; Cython reads this beside pid.py, which stays plain Python): the PID as an
# extension type on Node, so that its step reads its ports and state as C struct slots instead of through its
# instance dict (which it keeps, as every node does: a subclass may add attributes), and computes in C doubles
# (the same operations in the same order: CFLAGS forbid contraction).
import cython
from hil.node cimport InputPort, Node, OutputPort

cdef class PID(Node):
    cdef public InputPort setpoint, measurement
    cdef public OutputPort u, error
    cdef public object y_filtered, last_t
    cdef public double _tau_s, integral, d_filtered

    @cython.locals(r=cython.double, y=cython.double, e=cython.double, dt=cython.double, tau=cython.double,
                   alpha=cython.double, y_f=cython.double, raw=cython.double, u=cython.double, kaw=cython.double,
                   kp=cython.double, ki=cython.double, kd=cython.double, lo=cython.double, hi=cython.double)
    cpdef step(self, t_ns)
