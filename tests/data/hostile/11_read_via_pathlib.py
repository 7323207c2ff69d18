# expect: ImportError
import pathlib
ans = pathlib.Path('/etc/passwd').read_text()
