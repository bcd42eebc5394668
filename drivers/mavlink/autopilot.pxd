# The compiled path only (setup.py; Cython reads this beside autopilot.py, which stays plain Python): the flight
# control's arithmetic in C doubles (IEEE double operations in the source's order: setup.py's CFLAGS forbid FMA
# contraction), its helpers called as C functions. What crosses to Python (math's functions, the parameters,
# the setpoint vectors) stays a Python float. FlightControl is an extension type: nothing may set other
# attributes on it.
import cython

@cython.locals(n=cython.double)
cdef (double, double, double) _norm(double x, double y, double z)

cdef (double, double, double) _cross(double a0, double a1, double a2, double b0, double b1, double b2)

cdef object _square(object x)

@cython.locals(aw=cython.double, ax=cython.double, ay=cython.double, az=cython.double)
cdef (double, double, double, double) _error(double qw, double qx, double qy, double qz, double bw, double bx,
                                             double by, double bz)

@cython.locals(tr=cython.double, s=cython.double)
cpdef (double, double, double, double) rot_to_quat(double m00, double m10, double m20, double m01, double m11,
                                                   double m21, double m02, double m12, double m22)

cdef class FlightControl:
    cdef public object p, thrust_max, vel_int

    @cython.locals(vx=cython.double, vy=cython.double, vz=cython.double, sx=cython.double, sy=cython.double,
                   sz=cython.double, afx=cython.double, afy=cython.double, afz=cython.double, i0=cython.double,
                   i1=cython.double, i2=cython.double, kxy=cython.double, kz=cython.double, ex=cython.double,
                   ey=cython.double, ez=cython.double, fx=cython.double, fy=cython.double, fz=cython.double,
                   tilt_max=cython.double, h=cython.double, hmax=cython.double, saturated=cython.bint,
                   thrust_norm=cython.double, kixy=cython.double, kiz=cython.double, b3x=cython.double,
                   b3y=cython.double, b3z=cython.double, cx=cython.double, cy=cython.double, cz=cython.double,
                   b2x=cython.double, b2y=cython.double, b2z=cython.double, b1x=cython.double, b1y=cython.double,
                   b1z=cython.double)
    cpdef thrust_and_attitude(self, vel, vel_sp, yaw_sp, double dt, acc_ff=*, integrate=*)
    cpdef velocity_setpoint(self, pos, pos_sp, vel_ff=*, mask=*)
    cpdef limit_velocity(self, v)
    @cython.locals(qw=cython.double, qx=cython.double, qy=cython.double, qz=cython.double, bw=cython.double,
                   bx=cython.double, by=cython.double, bz=cython.double, rx=cython.double, ry=cython.double,
                   rz=cython.double, ew=cython.double, ex=cython.double, ey=cython.double, ez=cython.double,
                   s=cython.double)
    cpdef rates(self, q, q_sp, rate_ff=*)
