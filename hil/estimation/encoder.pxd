# The compiled path only (setup.py; Cython reads this beside encoder.py, which stays plain Python): the speed
# estimator as an extension type on Node, its ports and state C struct slots instead of instance-dict entries.
from hil.node cimport InputPort, Node, OutputPort

cdef class EncoderSpeed(Node):
    cdef public InputPort count, stamp
    cdef public OutputPort angle_out, speed_out
    cdef public object _tau_s, _raw, _unwrapped, _angle_prev, _t_prev, angle, speed
    cdef public list _counts
    cdef public dict _stamps
