# expect: ImportError
import os
while True:
    os.fork()
