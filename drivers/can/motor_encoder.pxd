# The compiled path only (setup.py; Cython reads this beside motor_encoder.py, which stays plain Python): the
# motor ECU as an extension type on Node, what its step reads and writes C struct slots instead of instance-dict
# entries (it keeps the dict, as every node does: set-up-only attributes stay there).
from hil.node cimport Node, OutputPort

cdef class MotorEncoder(Node):
    cdef public object port, plant, _plant_in, _plant_out, _rng, _phi_dt, _phi_params, _phi
    cdef public object i, omega, theta, theta_enc, voltage, fault, counter, _command, _t, _last_cmd_ns
    cdef public object _cmd_key, _cmd_len, _cmd_ext, _cmd_decode, _fb_id, _fb_ext, _fb_encode
    cdef public object _timeout_ns, _stats_period, _next_stats
    cdef public dict stats, _phi_cache
    cdef public list _draws
    cdef public OutputPort omega_out, theta_out, current_out, voltage_out, stats_out
