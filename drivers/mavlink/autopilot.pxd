# The compiled path only (setup.py; Cython reads this beside autopilot.py, which stays plain Python): the flight
# control's arithmetic in C doubles (IEEE double operations in the source's order: setup.py's CFLAGS forbid FMA
# contraction), its helpers called as C functions. What crosses to Python (math's functions, the parameters,
# the setpoint vectors) stays a Python float. FlightControl is an extension type: nothing may set other
# attributes on it.
import cython

@cython.locals(x=cython.double, y=cython.double, z=cython.double, n=cython.double)
cpdef tuple _norm(tuple v)

@cython.locals(a0=cython.double, a1=cython.double, a2=cython.double, b0=cython.double, b1=cython.double,
               b2=cython.double)
cpdef tuple _cross(tuple a, tuple b)

@cython.locals(m00=cython.double, m10=cython.double, m20=cython.double, m01=cython.double, m11=cython.double,
               m21=cython.double, m02=cython.double, m12=cython.double, m22=cython.double, tr=cython.double,
               s=cython.double)
cpdef tuple rot_to_quat(tuple b1, tuple b2, tuple b3)

cdef class FlightControl:
    cdef public object p, thrust_max, vel_int

    @cython.locals(kxy=cython.double, kz=cython.double, ex=cython.double, ey=cython.double, ez=cython.double,
                   tilt_max=cython.double, h=cython.double,
                   hmax=cython.double, saturated=cython.bint, thrust_norm=cython.double, kixy=cython.double,
                   kiz=cython.double, b1=tuple, b2=tuple, b3=tuple)
    cpdef thrust_and_attitude(self, vel, vel_sp, yaw_sp, double dt, acc_ff=*, integrate=*)
    cpdef velocity_setpoint(self, pos, pos_sp, vel_ff=*, mask=*)
    cpdef limit_velocity(self, v)
    @cython.locals(s=cython.double)
    cpdef rates(self, q, q_sp, rate_ff=*)
