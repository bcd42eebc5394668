# The compiled path only (setup.py; Cython reads this beside loop.py, which stays plain Python): the stepping
# loop's host, node and watchdog typed, so that every step's ``prepare``, ``arm`` and ``now_ns`` are C calls and
# a C store instead of method and attribute lookups through the types (the node's ``step`` stays a Python call:
# a node may rebind it). ``Engine`` stays a Python class (the benches rebind its ``run_until``).
import cython
from hil.engine.host cimport NodeHost
from hil.engine.watchdog cimport Armed
from hil.node cimport Node

@cython.locals(host=NodeHost, node=Node, dog=Armed, calls=list, paced=bint)
cpdef _run_ticks(engine, end_ns)
cpdef dict _others_sent(plan, elsewhere, list counts, t)
