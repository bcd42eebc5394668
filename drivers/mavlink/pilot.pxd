# The compiled path only (setup.py; Cython reads this beside pilot.py, which stays plain Python): the autopilot
# as an extension type, so that its state (read a few dozen times a step by its supervision and control) is
# slots of a C struct instead of an instance dict, its step's own methods C calls and its flight control's
# cascade a C call (autopilot.pxd). Every attribute stays public and a Python object (the values are the same);
# nothing may set others, nor patch the class.
from hil.drivers.mavlink.autopilot cimport FlightControl

cdef class Autopilot:
    cdef public object ap, thrust_max, missions, say, log, armed, mode, mode_after_disarm, target, target_yaw
    cdef public object speed, offboard, offboard_t, gcs_seen_t, link_lost, armed_t, landed_t, in_air
    cdef public object landed_state, mission_state, item_started, descending, rtl_phase, rtl_loiter_t, s
    cdef public object on_ground
    cdef public FlightControl fc

    cpdef observe(self, state, on_ground)
    cpdef offboard_fresh(self, t)
    cpdef supervise(self, t)
    cpdef _data_link(self, t)
    cpdef _land_detect(self, t)
    cpdef _progress(self, t)
    cpdef _landed_state(self)
    cpdef control(self, t, dt)
    cpdef _attitude_command(self, sp, q)
    cpdef _offboard_velocity(self, sp, pos, vel)
    cpdef _auto_velocity(self, pos)
