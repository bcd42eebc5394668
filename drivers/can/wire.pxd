# The compiled path only (setup.py; Cython reads this beside wire.py, which stays plain Python): a classic frame's
# CRC and stuffing, every new payload of every frame, in C integers (a CRC-15 register, a stuffing state < 9,
# counts of a few hundred bits: none near a C long's range).
import cython

@cython.locals(n_head=cython.long, s_nominal=cython.long, s_rest=cython.long, state=cython.long, reg=cython.long,
               stuff=cython.long, byte=cython.long, n=cython.long)
cpdef _classic_bits(arbitration_id, extended, remote, long length, bytes payload)
