# The compiled path only (setup.py; Cython reads this beside codec.py, which stays plain Python): a message's plan as
# an extension type, its parts C struct slots that packing and decoding read directly, and the frame's bytes and
# CRC handled as C values. Every attribute stays public (as the Python class's).
import cython

cdef class Plan:
    cdef public object cls, struct, frame, wire, arrays, order, picks, names, msgname, instance_field, instance_offset, make
    cdef public int mid, extra, size, nfields, decoded
    cdef public bint plain, direct
    cdef public tuple defaults, parts

@cython.locals(out=list, kind=cython.int, a=cython.Py_ssize_t, b=cython.Py_ssize_t)
cpdef _fields(Plan plan, tuple t)
@cython.locals(out=list, n=cython.Py_ssize_t, i=cython.Py_ssize_t)
cpdef list _flat(tuple arrays, values)
@cython.locals(tmp=cython.uint)
cpdef unsigned int _with_extra(unsigned int crc, unsigned int byte)
@cython.locals(mid=cython.int, full=bytes, end=cython.Py_ssize_t, buf=bytearray, crc=cython.uint)
cpdef bytearray _framed(Plan plan, values, int flags, mav)
@cython.locals(plan=Plan)
cpdef pack(msg, mav)
@cython.locals(plan=Plan, n=cython.Py_ssize_t)
cpdef pack_fields(cls, fields, mav)
cpdef _message(Plan plan, fields, h, bytearray msgbuf, crc)
@cython.locals(plan=Plan, mlen=cython.Py_ssize_t, mid=cython.int, crc=cython.uint, size=cython.Py_ssize_t,
               msgbuf=bytearray)
cpdef decode(mav, data, unpack=*)
