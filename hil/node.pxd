# The compiled path only (setup.py; Cython reads this beside node.py, which stays plain Python): the ports, the
# exchange base and the node base as extension types, so that every sample's path (publish, the sink's pending
# list, _advance) reads their attributes as slots of a C struct instead of through instance dicts and MRO
# lookups. Every attribute stays public (the engine, the transports and the tests read and write them as before);
# Node keeps an instance dict (user nodes are Python subclasses, free to add attributes), and a Python subclass
# of any of them works as on the pure path.
import cython

cdef class Node

cdef class InputPort:
    cdef public object name, schema, unit, msg, t_ns, _decode
    cdef public bint fresh
    cdef public list samples, _pending

    @cython.locals(pending=list, first=tuple, due=list)
    cpdef _advance(self, t_ns)
    cpdef _deliver(self, visible_at, order, header, payload)


cdef class OutputPort:
    cdef public object name, schema, unit, seq, _sink
    cdef public Node _node
    cdef public bint _scalar

    cpdef publish_value(self, value)


cdef class Exchange:
    cdef public object device, sent

    cpdef sync(self, others_sent, timeout_s, t_ns=*)


cdef class Node:
    cdef dict __dict__
    cdef public object name, params, ctx, now_ns, _log_port
    cdef public dict inputs, outputs, devices
    cdef public list exchanges
