# The compiled path only (setup.py; Cython reads this beside pid.py, which stays plain Python): the PID as an
# extension type on Node, so that its step reads its ports and state as C struct slots instead of through its
# instance dict (which it keeps, as every node does: a subclass may add attributes).
from hil.node cimport InputPort, Node, OutputPort

cdef class PID(Node):
    cdef public InputPort setpoint, measurement
    cdef public OutputPort u, error
    cdef public object _tau_s, integral, y_filtered, d_filtered, last_t
