# The compiled path only (setup.py; Cython reads this beside plant.py, which stays plain Python): the plant as an
# extension type, so that its step (advance, the state's update) reads its attributes as slots of a C struct and
# writes the state dict with dict calls, the blocks' value buffers typed memoryviews of C doubles (read and
# written without a list or a tuple between). Nothing may set other attributes.
import cython

cdef class X3DPlant:
    cdef public object path, start_values, variables, physical, model, _state, _inputs, _ground, cmd, last_t
    cdef public object _on_ground
    cdef public dict state
    cdef double[::1] _values, _commands

    cpdef advance(self, t_ns)
    @cython.locals(names=tuple, i=Py_ssize_t)
    cpdef observe(self, t_ns)
