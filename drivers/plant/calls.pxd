# The compiled path only (setup.py; Cython reads this beside calls.py, which stays plain Python): the calls as
# extension types whose arguments are C values (addresses as size_t), and the C functions that call the FMU's
# function pointers with them. The FMI signatures (fmi2Functions.h, fmi3Functions.h): every status an int
# enum, value references unsigned int, fmi3Boolean C99 bool; the value buffers, of any type, pass as pointers.

cdef extern from *:
    """
    #include <stdbool.h>
    #include <stddef.h>
    #include <stdint.h>
    typedef int (*hil_fmi2_values_fn)(void *, const unsigned int *, size_t, void *);
    typedef int (*hil_fmi3_values_fn)(void *, const unsigned int *, size_t, void *, size_t);
    typedef int (*hil_fmi2_step_fn)(void *, double, double, int);
    typedef int (*hil_fmi3_step_fn)(void *, double, double, bool, bool *, bool *, bool *, double *);

    static int _hil_fmi2_values(size_t fn, size_t instance, size_t vrs, size_t n, size_t values) {
        return ((hil_fmi2_values_fn)(uintptr_t)fn)((void *)(uintptr_t)instance, (const unsigned int *)(uintptr_t)vrs,
                                                   n, (void *)(uintptr_t)values);
    }
    static int _hil_fmi3_values(size_t fn, size_t instance, size_t vrs, size_t n, size_t values) {
        return ((hil_fmi3_values_fn)(uintptr_t)fn)((void *)(uintptr_t)instance, (const unsigned int *)(uintptr_t)vrs,
                                                   n, (void *)(uintptr_t)values, n);
    }
    static int _hil_fmi2_step(size_t fn, size_t instance, double t, double h) {
        return ((hil_fmi2_step_fn)(uintptr_t)fn)((void *)(uintptr_t)instance, t, h, 1);
    }
    static int _hil_fmi3_step(size_t fn, size_t instance, double t, double h, size_t event, size_t terminate,
                              size_t early, size_t last) {
        return ((hil_fmi3_step_fn)(uintptr_t)fn)((void *)(uintptr_t)instance, t, h, true, (bool *)(uintptr_t)event,
                                                 (bool *)(uintptr_t)terminate, (bool *)(uintptr_t)early,
                                                 (double *)(uintptr_t)last);
    }
    """
    int _hil_fmi2_values(size_t fn, size_t instance, size_t vrs, size_t n, size_t values)
    int _hil_fmi3_values(size_t fn, size_t instance, size_t vrs, size_t n, size_t values)
    int _hil_fmi2_step(size_t fn, size_t instance, double t, double h)
    int _hil_fmi3_step(size_t fn, size_t instance, double t, double h, size_t event, size_t terminate,
                       size_t early, size_t last)


cdef class ValuesCall:
    cdef object _keep, _ctypes
    cdef size_t _fn, _instance, _vrs, _n, _values
    cdef bint _fmi3

    cpdef int call(self) except? -1


cdef class StepCall:
    cdef object _keep, _ctypes, _t, _h
    cdef size_t _fn, _instance, _event, _terminate, _early, _last
    cdef bint _fmi3

    cpdef int call(self, double t, double h) except? -1
