# The compiled path only (setup.py; Cython reads this beside codec.py, which stays plain Python): a message's
# fields as extension types whose slots the encode and decode loops read as C struct members, and those loops C
# (the payload's words stay Python ints: a CAN FD frame's are 512 bits).
import cython

cdef int IDENTITY, LINEAR, LINEAR_INTEGER

cdef class _Field:
    cdef public object name, shift, mask, sign, scale, offset, lo, hi, raw_lo, raw_hi
    cdef public bint be
    cdef public int kind

    cpdef raw(self, v)


cdef class Codec:
    cdef public object message, _slow_encode, _slow_decode
    cdef public bint fast, le, be
    cdef public Py_ssize_t length
    cdef public tuple fields

    @cython.locals(f=_Field)
    cpdef decode(self, data)
    @cython.locals(f=_Field, given=dict)
    cpdef encode(self, values, strict=*)
