# The compiled path's chooser goes first, before any other hil module is imported (hil/compiled.py says why).
from hil import compiled as _compiled

_compiled.install()
