# The compiled path only (setup.py; Cython reads this beside host.py, which stays plain Python): the node's host
# as an extension type, so that ``prepare`` -- before every step of every node -- reads its state, the node's
# inputs and exchanges as C struct slots and calls the ports' ``_advance`` and the exchanges' ``sync`` directly.
# It keeps an instance dict (the benches time ``prepare`` by rebinding it on an instance).
import cython
from hil.node cimport InputPort, Exchange, Node

cdef class NodeHost:
    cdef dict __dict__
    cdef public object member, name, label, stall_timeout_s, _type
    cdef public Node node
    cdef public list _params, _opened
    cdef public tuple _inputs

    @cython.locals(port=InputPort, ex=Exchange)
    cpdef prepare(self, t_ns, dict others_sent)
