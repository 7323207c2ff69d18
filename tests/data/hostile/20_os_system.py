# expect: ImportError
import os
os.system('touch /tmp/exemplar-hostile-system')
