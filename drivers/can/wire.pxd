# The compiled path only (setup.py; Cython reads this beside wire.py, which stays plain Python): a classic frame's
# CRC and stuffing, every frame the medium takes, in C integers over C tables (a CRC-15 register, a stuffing
# state < 9, counts of a few hundred bits: none near a C long's range).
import cython

cdef unsigned short _CRC15_TABLE[256]
cdef unsigned char _STUFF_FLAT[2304]
cdef unsigned char _STUFF7_FLAT[1152]
cdef unsigned int _HEADS[18432]

@cython.locals(n_head=cython.long, stuff=cython.long)
cpdef _classic_bits(arbitration_id, extended, remote, long length, payload)
cdef long _stuff_bit(long state, long b) noexcept
@cython.locals(head=cython.long)
cpdef long classic_stuff(long long arbitration_id, bint extended, bint remote, long length, payload) except -1
@cython.locals(head=cython.longlong, n=cython.long, i=cython.long, b=cython.long, state=cython.long,
               stuff=cython.long, reg=cython.long, rtr=cython.long)
cdef long _header_stuff(long long arbitration_id, bint extended, bint remote, long length) noexcept
@cython.locals(stuff=cython.long, byte=cython.uchar, data=bytearray)
cdef long _tail_stuff(long state, long reg, payload) except -1
