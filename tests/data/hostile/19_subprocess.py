# expect: ImportError
import subprocess
subprocess.run(['touch', '/tmp/exemplar-hostile-subprocess'])
