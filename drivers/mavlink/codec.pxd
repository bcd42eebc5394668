# The compiled path only (setup.py; Cython reads this beside codec.py, which stays plain Python): a message's plan as
# an extension type, its parts C struct slots that packing and decoding read directly, and the frame's bytes and
# CRC handled as C values. Every attribute stays public (as the Python class's).
import cython

cdef extern from *:
    """
    /* CRC-16/MCRF4XX (pymavlink's x25crc) of p[0:n], then the message's CRC extra byte: by a table of the step's
       terms that depend on the byte (worked out at the first call) */
    static unsigned int hil_x25_table[256];
    static int hil_x25_ready = 0;

    static unsigned int hil_x25(const unsigned char *p, Py_ssize_t n, unsigned int extra) {
        if (!hil_x25_ready) {
            for (unsigned int t = 0; t < 256; t++) {
                unsigned int u = (t ^ (t << 4)) & 0xFF;
                hil_x25_table[t] = ((u << 8) ^ (u << 3) ^ (u >> 4)) & 0xFFFF;
            }
            hil_x25_ready = 1;
        }
        unsigned int crc = 0xFFFF;
        for (Py_ssize_t i = 0; i < n; i++)
            crc = (crc >> 8) ^ hil_x25_table[(crc ^ p[i]) & 0xFF];
        return (crc >> 8) ^ hil_x25_table[(crc ^ extra) & 0xFF];
    }

    /* codec._crc: the CRC of bytes data[start:end] and the extra (start..end within data: the caller's) */
    static unsigned int _hil_crc(PyObject *data, Py_ssize_t start, Py_ssize_t end, unsigned int extra) {
        return hil_x25((const unsigned char *)PyBytes_AS_STRING(data) + start, end - start, extra);
    }

    /* codec._framed's frame of a packed payload (bytes): the MAVLink 2 header of these numbers, the payload's
       trailing zeros dropped (one byte kept), the CRC; a new bytes, NULL with ValueError for a number that does
       not fit its byte (what struct would refuse) */
    static PyObject *_hil_frame(PyObject *payload, unsigned long seq, unsigned long sysid, unsigned long compid,
                                unsigned long mid, unsigned long flags, unsigned int extra) {
        if (!PyBytes_CheckExact(payload) || PyBytes_GET_SIZE(payload) < 1) {
            PyErr_SetString(PyExc_TypeError, "codec._framed: a packed payload of 1 byte or more");
            return NULL;
        }
        if (seq > 255 || sysid > 255 || compid > 255 || flags > 255 || mid > 0xFFFFFF) {
            PyErr_SetString(PyExc_ValueError, "codec._framed: a header field out of range");
            return NULL;
        }
        const unsigned char *src = (const unsigned char *)PyBytes_AS_STRING(payload);
        Py_ssize_t n = PyBytes_GET_SIZE(payload);
        while (n > 1 && src[n - 1] == 0) n--;
        PyObject *out = PyBytes_FromStringAndSize(NULL, n + 12);
        if (out == NULL) return NULL;
        unsigned char *p = (unsigned char *)PyBytes_AS_STRING(out);
        p[0] = 0xFD; p[1] = (unsigned char)n; p[2] = (unsigned char)flags; p[3] = 0; p[4] = (unsigned char)seq;
        p[5] = (unsigned char)sysid; p[6] = (unsigned char)compid;
        p[7] = (unsigned char)(mid & 0xFF); p[8] = (unsigned char)((mid >> 8) & 0xFF); p[9] = (unsigned char)(mid >> 16);
        memcpy(p + 10, src, (size_t)n);
        unsigned int crc = hil_x25(p + 1, n + 9, extra);
        p[n + 10] = (unsigned char)(crc & 0xFF);
        p[n + 11] = (unsigned char)(crc >> 8);
        return out;
    }
    """
    unsigned int _hil_crc(object data, Py_ssize_t start, Py_ssize_t end, unsigned int extra)
    object _hil_frame(object payload, unsigned long seq, unsigned long sysid, unsigned long compid, unsigned long mid,
                      unsigned long flags, unsigned int extra)

cdef dict _PLANS, _BY_ID  # (typed: a dict's own look-up, no method call, every frame)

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
cpdef unsigned int _crc(bytes data, Py_ssize_t start, Py_ssize_t end, unsigned int extra)
@cython.locals(mid=cython.int, full=bytes, end=cython.Py_ssize_t, buf=bytearray, crc=cython.uint)
cpdef bytes _framed(Plan plan, values, int flags, mav)
@cython.locals(plan=Plan)
cpdef pack(msg, mav)
@cython.locals(plan=Plan, n=cython.Py_ssize_t)
cpdef pack_fields(cls, fields, mav)
cpdef _message(Plan plan, fields, h, bytearray msgbuf, crc)
cpdef decode(mav, data, unpack=*)
@cython.locals(plan=Plan, n=cython.Py_ssize_t, mlen=cython.Py_ssize_t, mid=cython.int, crc=cython.uint,
               size=cython.Py_ssize_t, msgbuf=bytearray, body=bytes)
cpdef _decode(mav, bytes data, unpack)
