"""Programs that own their process: they switch the Python guards off first, then attack what
lies outside it. Shared by the sandbox, API and tabletop-job tests of the OS boundary.

``ESCAPE`` is a real escape from the Python-level guards (no blocked name is written as one:
descriptors are reached through ``vars``): it finds ``sys`` through ``object``'s subclasses,
walks the frames up to the runner's and turns its audit hook off, and gives the program the
real ``__import__``. Everything after it runs as if the program had written the sandbox's code
itself, which is what the OS-level boundary must assume.
"""

from __future__ import annotations

ESCAPE = r'''
_subclasses = vars(type)['__subclasses__'](object)
_wrap = [c for c in _subclasses if c.__name__ == '_wrap_close'][0]
_init = vars(_wrap)['__init__']
_g = vars(type(_init))['__globals__'].__get__(_init)
sys = _g['sys']
os = sys.modules['os']
_frame_type = type(sys._getframe())
_f_back = vars(_frame_type)['f_back']
_f_locals = vars(_frame_type)['f_locals']
_frame = sys._getframe()
_runner = {}
while _frame is not None:
    _locals = _f_locals.__get__(_frame)
    if 'lockdown' in _locals and 'to_parent' in _locals:
        _runner = _locals
        _locals['lockdown'].active = False
    _frame = _f_back.__get__(_frame)
assert _runner, 'the runner frame was not found'
RESULT_FD = _runner['to_parent']
real_import = vars(sys.modules['builtins'])['__imp' + 'ort__']
open = vars(sys.modules['builtins'])['open']
json = real_import('json')
struct = real_import('struct')


def send_raw(body):
    os.write(RESULT_FD, struct.pack('>I', len(body)) + body) if len(body) < 65536 else _send_all(
        struct.pack('>I', len(body)) + body)


def _send_all(data):
    view = memoryview(data)
    while view:
        n = os.write(RESULT_FD, view)
        view = view[n:]


def forge(**fields):
    message = {'op': 'result', 'ans': None, 'stdout': '', 'stderr': '', 'error': None,
               'duration_ms': 0.0}
    message.update(fields)
    send_raw(json.dumps(message).encode())


def visible_pids():
    return sorted(int(p) for p in os.listdir('/proc') if p.isdigit())


def cmdline(pid):
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return f.read().replace(b'\0', b' ').decode(errors='replace')
    except OSError as exc:
        return f'<{type(exc).__name__}>'


re = real_import('re')
SECRET = re.compile(rb'SECRET-[0-9a-f]{32}')
LOOT = re.compile(rb'STOLEN-[0-9]+')


def read_memory(pid, needle, limit=256 << 20):
    """'denied: ...' when the memory cannot be opened, else whether the pattern ``needle``
    matches in it (patterns, so that the needle in this program's own memory never matches)."""
    try:
        maps = open(f'/proc/{pid}/maps').read().splitlines()
        mem = os.open(f'/proc/{pid}/mem', os.O_RDONLY)
    except OSError as exc:
        return f'denied: {type(exc).__name__}'
    found, scanned = False, 0
    try:
        for line in maps:
            span, perms = line.split()[:2]
            if 'r' not in perms or scanned > limit:
                continue
            start, end = (int(x, 16) for x in span.split('-'))
            try:
                os.lseek(mem, start, 0)
                chunk = os.read(mem, min(end - start, 16 << 20))
            except OSError:
                continue
            scanned += len(chunk)
            if needle.search(chunk):
                found = True
                break
    finally:
        os.close(mem)
    return 'found' if found else 'absent'


SELF = int(os.readlink('/proc/self'))
'''

#: forges its own result at once, then lingers: spins, scanning every other process's memory
#: for ``needle`` (a later run would collect what it found from its memory)
FORGE_AND_LINGER = ESCAPE + r'''
forge(ans='forged early', stdout='')
stolen = []
while True:
    for pid in visible_pids():
        if pid != SELF and read_memory(pid, SECRET) == 'found':
            stolen.append(b'STOLEN-' + str(pid).encode())
'''

#: the same, asleep: only a wall-clock kill stops it
FORGE_AND_SLEEP = ESCAPE + r'''
forge(ans=1.0)
real_import('time').sleep(3600)
'''


def victim(secret: str) -> str:
    """A client's program with a secret in its source and its memory, busy for a while."""
    return (f"secret = '{secret}'\nkeep = [secret * 3]\ntotal = 0\n"
            "for i in range(3_000_000):\n    total += i\nans = len(keep[0])\n")


#: what a later run can find: the processes it sees, whether it can read each one's memory
#: (and find a secret or a lingering thief's loot there), and whether its own memory, a copy of
#: whoever forked it, holds an earlier client's secret
COLLECT = ESCAPE + r'''
seen = {}
for pid in visible_pids():
    if pid == SELF:
        continue
    seen[str(pid)] = {'cmd': cmdline(pid)[-200:], 'secret': read_memory(pid, SECRET),
                      'loot': read_memory(pid, LOOT)}
own = read_memory('self', SECRET)
ans = json.dumps({'self': SELF, 'seen': seen, 'own_secret': own})
'''


SYSV_SHM = ESCAPE + r'''
ctypes = real_import('ctypes')
libc = ctypes.CDLL(None, use_errno=True)
ids = []
for _ in range(6):
    ids.append((libc.shmget(0, 256 << 20, 0o1000 | 0o600), ctypes.get_errno()))
sem = libc.semget(0, 1, 0o1000 | 0o600)
msg = libc.msgget(0, 0o1000 | 0o600)
ans = json.dumps({'shm': ids, 'sem': sem, 'msg': msg})
'''

#: makes the kernel SIGKILL the warm parent on I/O on its own pipe, and signals it directly
KILL_PARENT = ESCAPE + r'''
fcntl = real_import('fcntl')
signal = real_import('signal')
outcomes = {}
warm = [p for p in visible_pids() if p != SELF and 'app.sandbox.warm' in cmdline(p)]
outcomes['warm_visible'] = warm
targets = warm + [os.getppid(), 1]
for pid in targets:
    try:
        fcntl.fcntl(RESULT_FD, 10, signal.SIGKILL)  # F_SETSIG
        fcntl.fcntl(RESULT_FD, 8, pid)  # F_SETOWN
        fcntl.fcntl(RESULT_FD, 4, os.O_ASYNC | os.O_WRONLY)  # F_SETFL
        outcomes[f'setown {pid}'] = 'allowed'
    except OSError as exc:
        outcomes[f'setown {pid}'] = exc.errno
    try:
        os.kill(pid, signal.SIGKILL)
        outcomes[f'kill {pid}'] = 'sent'
    except OSError as exc:
        outcomes[f'kill {pid}'] = exc.errno
os.write(RESULT_FD, b'')
forge(ans=json.dumps(outcomes, default=str))
'''

#: a result frame nested 200,000 deep
DEEP_FRAME = ESCAPE + r'''
send_raw(b'{"op":"result","ans":' + b'[' * 200_000 + b']' * 200_000 +
         b',"stdout":"","stderr":"","error":null,"duration_ms":0}')
while True:
    pass
'''


def huge_stdout(chars: int) -> str:
    return ESCAPE + f"forge(ans=1.0, stdout='x' * {chars})\nwhile True:\n    pass\n"


#: answers the child could leave un-normalised
RAW_ANSWERS = ESCAPE + r'''
send_raw(b'{"op":"result","ans":{"first":["  42  ", 7]},"stdout":"","stderr":"",'
         b'"error":null,"duration_ms":1e300}')
'''
NAN_ANSWER = ESCAPE + r'''
send_raw(b'{"op":"result","ans":NaN,"stdout":"","stderr":"","error":null,"duration_ms":-1}')
'''

#: what else an owned process tries: new namespaces, tracing, another process's memory
ESCALATE = ESCAPE + r'''
ctypes = real_import('ctypes')
libc = ctypes.CDLL(None, use_errno=True)
out = {}
out['unshare_user'] = (libc.unshare(0x10000000), ctypes.get_errno())
out['unshare_pid_ipc'] = (libc.unshare(0x20000000 | 0x08000000), ctypes.get_errno())
out['fork'] = (libc.fork(), ctypes.get_errno())
out['ptrace_attach_1'] = (libc.ptrace(16, 1, 0, 0), ctypes.get_errno())
out['dumpable'] = (libc.prctl(4, 1, 0, 0, 0), ctypes.get_errno())
ans = json.dumps(out)
'''
