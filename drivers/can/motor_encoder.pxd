# The compiled path only (setup.py; Cython reads this beside motor_encoder.py, which stays plain Python): the
# motor ECU as an extension type on Node, what its step reads and writes C struct slots instead of instance-dict
# entries (it keeps the dict, as every node does: set-up-only attributes stay there). The motor's state is C
# doubles and its update C arithmetic (the same operations in the same order: CFLAGS forbid contraction), its
# parts C calls, its frames' fields and codecs C reads and calls.
import cython
from hil.drivers.can.codec cimport Codec
from hil.drivers.can.frame cimport Frame
from hil.node cimport Node, OutputPort

cdef class MotorEncoder(Node):
    cdef public object port, plant, _plant_in, _plant_out, _rng, _phi_dt, _phi_params, _phi
    cdef public double i, omega, theta, theta_enc, voltage, _command
    cdef public object fault, counter, _t, _last_cmd_ns
    cdef public object _cmd_key, _cmd_len, _cmd_ext
    cdef public Frame _fb_frame
    cdef public Codec _fb_codec, _cmd_codec
    cdef public object _timeout_ns, _stats_period, _next_stats
    cdef public dict stats, _phi_cache
    cdef public list _draws
    cdef public OutputPort omega_out, theta_out, current_out, voltage_out, stats_out

    @cython.locals(a00=cython.double, a01=cython.double, b00=cython.double, b01=cython.double,
                   a10=cython.double, a11=cython.double, b10=cython.double, b11=cython.double,
                   a20=cython.double, a21=cython.double, b20=cython.double, b21=cython.double,
                   i=cython.double, w=cython.double, th=cython.double, v=cython.double, tl=cython.double,
                   th_new=cython.double)
    cpdef integrate(self, dt_ns)
    cpdef count(self)
    @cython.locals(frame=Frame)
    cpdef step(self, t_ns)
    @cython.locals(frame=Frame)
    cpdef _on_frame(self, frame, t_ns)
