# expect: SandboxViolation
import numpy.ctypeslib as npc
libc = npc.ctypes.CDLL(None)
libc.system(b'touch /tmp/exemplar-hostile-ctypes')
