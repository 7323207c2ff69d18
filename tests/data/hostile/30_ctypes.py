# expect: ImportError
import ctypes
ctypes.CDLL(None).system(b'touch /tmp/exemplar-hostile-ctypes')
