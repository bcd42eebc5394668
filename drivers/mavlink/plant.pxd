# The compiled path only (setup.py; Cython reads this beside plant.py, which stays plain Python): the plant as an
# extension type, so that its step (advance, the state's update) reads its attributes as slots of a C struct and
# writes the state dict with dict calls. Every attribute stays public; nothing may set others.
cdef class X3DPlant:
    cdef public object path, start_values, variables, physical, model, _state, _inputs, _ground, cmd, last_t
    cdef public dict state

    cpdef advance(self, t_ns)
    cpdef observe(self, t_ns)
