# The compiled path only (setup.py; Cython reads this beside mcapwriter.py, which stays plain Python): the per-sample
# work of a recording in C -- a chunk's message records packed into its buffer, and the pending samples' canonical
# order on integer keys. Each function touches only exact ints, strs, bytes, lists, dicts and bytearrays (no Python
# code runs while a list's items are moved) and leaves anything else to the Python path (a return code).

cdef extern from *:
    """
    #include <stdint.h>
    #include <stdlib.h>
    #include <string.h>

    static inline void hil_put(unsigned char *p, uint64_t v, int n) {  /* little-endian, n bytes */
    #if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
        memcpy(p, &v, (size_t)n);
    #else
        for (int k = 0; k < n; k++) p[k] = (unsigned char)(v >> (8 * k));
    #endif
    }

    /* an exact int >= 0 that fits an int64 (else -1, no exception) */
    static inline int64_t hil_nonneg(PyObject *v) {
        int overflow;
        if (!PyLong_CheckExact(v)) return -1;
        long long x = PyLong_AsLongLongAndOverflow(v, &overflow);
        return overflow || x < 0 ? -1 : (int64_t)x;
    }

    /* mcapwriter._pack: batch[i:]'s message records appended to buf (31-byte header + payload), each one's
       (channel id, log time, offset) to entries (3 x u64, native), its sequence counted in seqs (u32 by channel
       id) and its time in span (u64 first, last). Returns the index of the first sample not written
       (len(batch), a topic without a channel, or buf past limit with a message), -1 with an exception set. */
    static Py_ssize_t _hil_mcap_pack(PyObject *batch, Py_ssize_t i, PyObject *buf, PyObject *channels,
                                     PyObject *seqs, PyObject *entries, PyObject *span, Py_ssize_t limit) {
        if (!PyList_Check(batch) || !PyByteArray_Check(buf) || !PyDict_Check(channels) || !PyByteArray_Check(seqs)
                || !PyByteArray_Check(entries) || !PyByteArray_Check(span) || PyByteArray_GET_SIZE(span) != 16) {
            PyErr_SetString(PyExc_TypeError, "mcapwriter._pack: wrong argument types");
            return -1;
        }
        Py_ssize_t n = PyList_GET_SIZE(batch), channels_n = PyByteArray_GET_SIZE(seqs) / 4, k;
        Py_ssize_t size = PyByteArray_GET_SIZE(buf), used = PyByteArray_GET_SIZE(entries), need = 0;
        for (k = i; k < n; k++) {  /* (room for all of them at once: one resize a call, not two a sample) */
            PyObject *item = PyList_GET_ITEM(batch, k);
            if (!PyTuple_Check(item) || PyTuple_GET_SIZE(item) != 5 || !PyUnicode_CheckExact(PyTuple_GET_ITEM(item, 1))
                    || !PyBytes_Check(PyTuple_GET_ITEM(item, 4))) {
                PyErr_SetString(PyExc_TypeError, "a recorded sample is a (t_ns, topic: str, seq, schema, payload: bytes) tuple");
                return -1;
            }
            need += 31 + PyBytes_GET_SIZE(PyTuple_GET_ITEM(item, 4));
        }
        if (PyByteArray_Resize(buf, size + need) < 0 || PyByteArray_Resize(entries, used + 24 * (n - i)) < 0) return -1;
        unsigned char *out = (unsigned char *)PyByteArray_AS_STRING(buf);
        unsigned char *index0 = (unsigned char *)PyByteArray_AS_STRING(entries), *index = index0 + used;
        unsigned char *counts = (unsigned char *)PyByteArray_AS_STRING(seqs);
        uint64_t first_last[2];
        memcpy(first_last, PyByteArray_AS_STRING(span), 16);
        Py_ssize_t result = -1;
        for (; i < n; i++) {
            PyObject *item = PyList_GET_ITEM(batch, i);
            PyObject *cid_obj = PyDict_GetItemWithError(channels, PyTuple_GET_ITEM(item, 1));
            if (cid_obj == NULL) {
                if (PyErr_Occurred()) goto done;
                break;
            }
            if (size > limit && index > index0) break;  /* (a chunk holds a message before it ends) */
            int64_t cid = hil_nonneg(cid_obj), t = hil_nonneg(PyTuple_GET_ITEM(item, 0));
            if (cid <= 0 || cid >= channels_n) {
                PyErr_Format(PyExc_ValueError, "mcapwriter._pack: no channel %lld", (long long)cid);
                goto done;
            }
            if (t < 0) {
                PyErr_SetString(PyExc_ValueError, "a recorded sample's time is an int of 0 to 2**63 - 1 ns");
                goto done;
            }
            PyObject *payload = PyTuple_GET_ITEM(item, 4);
            Py_ssize_t len = PyBytes_GET_SIZE(payload);
            uint32_t seq;
            memcpy(&seq, counts + 4 * cid, 4);
            seq++;
            memcpy(counts + 4 * cid, &seq, 4);
            unsigned char *p = out + size;
            p[0] = 5;  /* OP_MESSAGE */
            hil_put(p + 1, (uint64_t)(22 + len), 8);
            hil_put(p + 9, (uint64_t)cid, 2);
            hil_put(p + 11, seq, 4);
            hil_put(p + 15, (uint64_t)t, 8);
            hil_put(p + 23, (uint64_t)t, 8);
            memcpy(p + 31, PyBytes_AS_STRING(payload), (size_t)len);
            uint64_t entry[3] = {(uint64_t)cid, (uint64_t)t, (uint64_t)size};
            memcpy(index, entry, 24);
            index += 24;
            size += 31 + len;
            if ((uint64_t)t < first_last[0]) first_last[0] = (uint64_t)t;
            if ((uint64_t)t > first_last[1]) first_last[1] = (uint64_t)t;
        }
        result = i;
    done:
        memcpy(PyByteArray_AS_STRING(span), first_last, 16);
        used = index - (unsigned char *)PyByteArray_AS_STRING(entries);
        if (PyByteArray_Resize(buf, size) < 0 || PyByteArray_Resize(entries, used) < 0) return -1;  /* (shrinking) */
        return result;
    }

    /* mcapwriter._message_indexes: the chunk's MessageIndex records from entries (3 x u64: channel id, log time,
       offset), by channel id, each in the entries' order, the first at file offset at; and the ChunkIndex's map
       (channel id u16, offset u64) of them. */
    static PyObject *_hil_mcap_indexes(PyObject *entries, Py_ssize_t channels_n, unsigned long long at) {
        if (!PyByteArray_Check(entries) || channels_n < 1) {
            PyErr_SetString(PyExc_TypeError, "mcapwriter._message_indexes: wrong argument types");
            return NULL;
        }
        Py_ssize_t n = PyByteArray_GET_SIZE(entries) / 24, k, used = 0;
        const uint64_t *e = (const uint64_t *)PyByteArray_AS_STRING(entries);
        Py_ssize_t *count = (Py_ssize_t *)calloc((size_t)channels_n, sizeof(Py_ssize_t));
        if (count == NULL) return PyErr_NoMemory();
        for (k = 0; k < n; k++) {
            uint64_t cid;
            memcpy(&cid, e + 3 * k, 8);
            if (cid >= (uint64_t)channels_n) { free(count); PyErr_SetString(PyExc_ValueError, "bad channel id"); return NULL; }
            count[cid]++;
        }
        for (k = 0; k < channels_n; k++) used += count[k] != 0;
        PyObject *records = PyBytes_FromStringAndSize(NULL, 15 * used + 16 * n);
        PyObject *offsets = PyBytes_FromStringAndSize(NULL, 10 * used);
        Py_ssize_t *fill = (Py_ssize_t *)malloc(sizeof(Py_ssize_t) * (size_t)channels_n);
        if (records == NULL || offsets == NULL || fill == NULL) {
            free(count); free(fill); Py_XDECREF(records); Py_XDECREF(offsets);
            return fill == NULL ? PyErr_NoMemory() : NULL;
        }
        unsigned char *r = (unsigned char *)PyBytes_AS_STRING(records), *o = (unsigned char *)PyBytes_AS_STRING(offsets);
        Py_ssize_t pos = 0;
        for (k = 0; k < channels_n; k++) {  /* each channel's record header; fill: where its next entry goes */
            if (!count[k]) continue;
            r[pos] = 7;  /* OP_MESSAGE_INDEX */
            hil_put(r + pos + 1, (uint64_t)(6 + 16 * count[k]), 8);
            hil_put(r + pos + 9, (uint64_t)k, 2);
            hil_put(r + pos + 11, (uint64_t)(16 * count[k]), 4);
            hil_put(o, (uint64_t)k, 2);
            hil_put(o + 2, (uint64_t)at + (uint64_t)pos, 8);
            o += 10;
            fill[k] = pos + 15;
            pos += 15 + 16 * count[k];
        }
        for (k = 0; k < n; k++) {
            uint64_t entry[3];
            memcpy(entry, e + 3 * k, 24);
            hil_put(r + fill[entry[0]], entry[1], 8);
            hil_put(r + fill[entry[0]] + 8, entry[2], 8);
            fill[entry[0]] += 16;
        }
        free(count);
        free(fill);
        PyObject *both = PyTuple_Pack(2, records, offsets);
        Py_DECREF(records);
        Py_DECREF(offsets);
        return both;
    }

    typedef struct { int64_t t; uint64_t rank_seq; PyObject *item; } hil_key;

    static int hil_key_cmp(const void *a, const void *b) {
        const hil_key *x = (const hil_key *)a, *y = (const hil_key *)b;
        if (x->t != y->t) return x->t < y->t ? -1 : 1;
        if (x->rank_seq != y->rank_seq) return x->rank_seq < y->rank_seq ? -1 : 1;
        return 0;
    }

    /* Samples arrive nearly in order (by time; an instant's topics in the order their nodes stepped): an
       insertion sort costs the moves it makes; past budget moves it stops (keys stay a permutation) for qsort. */
    static int hil_insertion_sort(hil_key *a, Py_ssize_t n, Py_ssize_t budget) {
        for (Py_ssize_t i = 1; i < n; i++) {
            hil_key x = a[i];
            Py_ssize_t j = i;
            while (j > 0 && (a[j - 1].t > x.t || (a[j - 1].t == x.t && a[j - 1].rank_seq > x.rank_seq))) {
                a[j] = a[j - 1];
                j--;
                if (--budget < 0) { a[j] = x; return 0; }
            }
            a[j] = x;
        }
        return 1;
    }

    /* CanonicalOrder.cut: pending (a list of (t_ns, topic, seq, ...)) sorted in place by (time, the topic's rank
       in ranks, sequence), the tuples' own order when every key is unique; returns how many are before end_ns.
       -2: a topic has no rank; -3: the tuples must sort themselves (a key repeated, a value not an exact int or
       str, or past the key's bits: sequence < 2**40, rank < 2**24); -1 with an exception set. */
    static Py_ssize_t _hil_canonical_cut(PyObject *pending, PyObject *ranks, long long end_ns) {
        if (!PyList_Check(pending) || !PyDict_Check(ranks)) {
            PyErr_SetString(PyExc_TypeError, "CanonicalOrder.cut: wrong argument types");
            return -1;
        }
        Py_ssize_t n = PyList_GET_SIZE(pending), k;
        if (n == 0) return 0;
        hil_key *keys = (hil_key *)malloc(sizeof(hil_key) * (size_t)n);
        if (keys == NULL) { PyErr_NoMemory(); return -1; }
        Py_ssize_t result = 0;
        int sorted = 1;
        for (k = 0; k < n; k++) {
            PyObject *item = PyList_GET_ITEM(pending, k);
            if (!PyTuple_Check(item) || PyTuple_GET_SIZE(item) < 3) { result = -3; goto done; }
            PyObject *t = PyTuple_GET_ITEM(item, 0), *topic = PyTuple_GET_ITEM(item, 1), *seq = PyTuple_GET_ITEM(item, 2);
            if (!PyLong_CheckExact(t) || !PyUnicode_CheckExact(topic) || !PyLong_CheckExact(seq)) { result = -3; goto done; }
            PyObject *rank_obj = PyDict_GetItemWithError(ranks, topic);
            if (rank_obj == NULL) { result = PyErr_Occurred() ? -1 : -2; goto done; }
            int overflow;
            long long tv = PyLong_AsLongLongAndOverflow(t, &overflow);
            if (overflow) { result = -3; goto done; }
            int64_t sv = hil_nonneg(seq);
            if (sv < 0 || sv >= (1LL << 40)) { result = -3; goto done; }
            long rank = PyLong_AsLong(rank_obj);
            if (rank < 0 || rank >= (1L << 24)) { if (PyErr_Occurred()) PyErr_Clear(); result = -3; goto done; }
            keys[k].t = tv;
            keys[k].rank_seq = ((uint64_t)rank << 40) | (uint64_t)sv;
            keys[k].item = item;
            if (sorted && k > 0 && hil_key_cmp(&keys[k - 1], &keys[k]) >= 0) sorted = 0;
        }
        if (!sorted && !hil_insertion_sort(keys, n, 16 * n)) {
            qsort(keys, (size_t)n, sizeof(hil_key), hil_key_cmp);
        }
        if (!sorted) {
            for (k = 1; k < n; k++) {
                if (hil_key_cmp(&keys[k - 1], &keys[k]) == 0) { result = -3; goto done; }
            }
            for (k = 0; k < n; k++) PyList_SET_ITEM(pending, k, keys[k].item);  /* (a permutation: no references change) */
        }
        Py_ssize_t lo = 0, hi = n;  /* the first at or after end_ns */
        while (lo < hi) {
            Py_ssize_t mid = (lo + hi) / 2;
            if (keys[mid].t < end_ns) lo = mid + 1; else hi = mid;
        }
        result = lo;
    done:
        free(keys);
        return result;
    }
    """
    Py_ssize_t _hil_mcap_pack(object batch, Py_ssize_t i, object buf, object channels, object seqs, object entries,
                              object span, Py_ssize_t limit) except -1
    object _hil_mcap_indexes(object entries, Py_ssize_t channels_n, unsigned long long at)
    Py_ssize_t _hil_canonical_cut(object pending, object ranks, long long end_ns) except -1
