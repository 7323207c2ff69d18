"""A seccomp-BPF filter for sandboxed children, assembled here so no library is needed.

The filter is a deny-list (the Python runtime needs many ordinary system calls): it refuses,
with ``EPERM``/``EROFS``, everything that would let a program leave its process: new processes
(fork, vfork, clone without CLONE_THREAD, exec), sockets, writes to the file system (opens with a
write flag, unlink, rename, mkdir, chmod, ...), signals to any process but itself, tracing other
processes, raising resource limits, mounts and namespaces, kernel keyrings, BPF, io_uring.
It is built per child because the "signals only to itself" rule embeds the child's pid.

Only x86_64 is supported; elsewhere :func:`seccomp_supported` is False and the sandbox falls back
to rlimits, audit hooks and (where present) namespaces.
"""

from __future__ import annotations

import ctypes
import errno
import functools
import os
import platform
import struct

_AUDIT_ARCH_X86_64 = 0xC000003E
_X32_SYSCALL_BIT = 0x40000000

# BPF opcodes
_LD_W_ABS = 0x20
_JEQ_K = 0x15
_JGE_K = 0x35
_JSET_K = 0x45
_RET_K = 0x06

_RET_ALLOW = 0x7FFF0000
_RET_KILL_PROCESS = 0x80000000
_RET_ERRNO = 0x00050000

_OFF_NR = 0
_OFF_ARCH = 4


def _arg_lo(i: int) -> int:
    return 16 + 8 * i


def _arg_hi(i: int) -> int:
    return 20 + 8 * i


# x86_64 system call numbers (asm/unistd_64.h)
_DENY_EPERM = {
    "socket": 41, "connect": 42, "accept": 43, "bind": 49, "listen": 50, "socketpair": 53,
    "accept4": 288, "fork": 57, "vfork": 58, "execve": 59, "execveat": 322,
    "ptrace": 101, "process_vm_readv": 310, "process_vm_writev": 311, "kcmp": 312,
    "mount": 165, "umount2": 166, "pivot_root": 155, "chroot": 161, "unshare": 272,
    "setns": 308, "open_tree": 428, "move_mount": 429, "fsopen": 430, "fsconfig": 431,
    "fsmount": 432, "fspick": 433, "mount_setattr": 442,
    "bpf": 321, "perf_event_open": 298, "userfaultfd": 323, "seccomp": 317,
    "keyctl": 250, "add_key": 248, "request_key": 249,
    "io_uring_setup": 425, "io_uring_enter": 426, "io_uring_register": 427,
    "kexec_load": 246, "kexec_file_load": 320, "init_module": 175, "finit_module": 313,
    "delete_module": 176, "reboot": 169, "swapon": 167, "swapoff": 168,
    "sethostname": 170, "setdomainname": 171, "acct": 163, "quotactl": 179, "iopl": 172,
    "ioperm": 173, "open_by_handle_at": 304, "name_to_handle_at": 303, "personality": 135,
    "uselib": 134, "setrlimit": 160, "memfd_create": 319,
    "pidfd_open": 434, "pidfd_getfd": 438, "pidfd_send_signal": 424,
    "truncate": 76, "ftruncate": 77, "rename": 82, "renameat": 264, "renameat2": 316,
    "mkdir": 83, "mkdirat": 258, "rmdir": 84, "creat": 85, "link": 86, "linkat": 265,
    "unlink": 87, "unlinkat": 263, "symlink": 88, "symlinkat": 266, "chmod": 90,
    "fchmod": 91, "fchmodat": 268, "chown": 92, "fchown": 93, "lchown": 94, "fchownat": 260,
    "mknod": 133, "mknodat": 259, "utime": 132, "utimes": 235, "utimensat": 280,
    "futimesat": 261, "openat2": 437,
    # SysV and POSIX IPC: memory outside the run's limit, and a channel between runs
    "shmget": 29, "shmat": 30, "shmctl": 31, "shmdt": 67, "semget": 64, "semop": 65,
    "semctl": 66, "semtimedop": 220, "msgget": 68, "msgsnd": 69, "msgrcv": 70, "msgctl": 71,
    "mq_open": 240, "mq_unlink": 241, "mq_timedsend": 242, "mq_timedreceive": 243,
    "mq_notify": 244, "mq_getsetattr": 245,
}
_NR_OPEN, _NR_OPENAT = 2, 257
_NR_CLONE, _NR_CLONE3 = 56, 435
_NR_PRLIMIT64 = 302
_NR_KILL, _NR_TKILL, _NR_TGKILL = 62, 200, 234
_NR_RT_SIGQUEUEINFO, _NR_RT_TGSIGQUEUEINFO = 129, 297
_NR_FCNTL, _NR_PRCTL = 72, 157
# fcntl commands that make the kernel signal another process on I/O (F_SETOWN, F_SETSIG,
# F_SETOWN_EX), and prctl(PR_SET_DUMPABLE): a run stays unreadable to the next one
_FCNTL_SIGNAL_OWNER = (8, 10, 15)
_PR_SET_DUMPABLE = 4

_CLONE_THREAD = 0x00010000
# O_WRONLY | O_RDWR | O_CREAT | O_TRUNC | O_APPEND | __O_TMPFILE
_OPEN_WRITE_FLAGS = 0x1 | 0x2 | 0x40 | 0x200 | 0x400 | 0x400000


def seccomp_supported() -> bool:
    """True where this module can build and install a filter (x86_64 Linux with seccomp)."""
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        return False
    try:
        with open("/proc/self/status") as f:
            return "Seccomp:" in f.read()
    except OSError:
        return False


class _Asm:
    def __init__(self) -> None:
        self.code: list[tuple[int, int, int, int]] = []

    def op(self, code: int, k: int, jt: int = 0, jf: int = 0) -> None:
        self.code.append((code, jt, jf, k & 0xFFFFFFFF))

    def load(self, offset: int) -> None:
        self.op(_LD_W_ABS, offset)

    def ret(self, value: int) -> None:
        self.op(_RET_K, value)

    def pack(self) -> bytes:
        return b"".join(struct.pack("<HBBI", c, jt, jf, k) for c, jt, jf, k in self.code)


_PROCESS_RULES = ("fork", "vfork")  # kept out of the warm parent's filter, which forks
_SETRLIMIT = "setrlimit"


def _header(a: _Asm) -> None:
    a.load(_OFF_ARCH)
    a.op(_JEQ_K, _AUDIT_ARCH_X86_64, jt=1, jf=0)
    a.ret(_RET_KILL_PROCESS)
    a.load(_OFF_NR)
    a.op(_JGE_K, _X32_SYSCALL_BIT, jt=0, jf=1)
    a.ret(_RET_KILL_PROCESS)


def build_parent_filter() -> bytes:
    """The warm parent's filter: no exec, sockets, file writes, mounts, tracing, ... but it may
    still fork, signal and set limits, which its children need (their own filter forbids it)."""
    eperm = _RET_ERRNO | errno.EPERM
    a = _Asm()
    _header(a)
    keep = set(_PROCESS_RULES) | {_SETRLIMIT}
    for nr in sorted({n for name, n in _DENY_EPERM.items() if name not in keep}):
        a.op(_JEQ_K, nr, jt=0, jf=1)
        a.ret(eperm)
    # open(path, flags) / openat(dirfd, path, flags): refuse any write intent
    for nr, flags_arg in ((_NR_OPEN, 1), (_NR_OPENAT, 2)):
        a.load(_OFF_NR)
        a.op(_JEQ_K, nr, jt=0, jf=3)
        a.load(_arg_lo(flags_arg))
        a.op(_JSET_K, _OPEN_WRITE_FLAGS, jt=0, jf=1)
        a.ret(_RET_ERRNO | errno.EROFS)
    a.ret(_RET_ALLOW)
    return a.pack()


def build_child_filter(pid: int, allow_threads: bool = False) -> tuple[bytes, list[int]]:
    """The filter a child adds on top of its parent's: no new processes, no limit changes,
    signals only to itself. Returns the program and the byte offsets where ``pid`` sits."""
    eperm = _RET_ERRNO | errno.EPERM
    a = _Asm()
    _header(a)
    for name in (*_PROCESS_RULES, _SETRLIMIT):
        a.op(_JEQ_K, _DENY_EPERM[name], jt=0, jf=1)
        a.ret(eperm)
    # clone3 cannot be inspected (its flags live in memory): ENOSYS makes libc fall back to clone
    a.op(_JEQ_K, _NR_CLONE3, jt=0, jf=1)
    a.ret(_RET_ERRNO | errno.ENOSYS)

    # clone: threads only (and only when allowed), never a new process
    a.load(_OFF_NR)
    a.op(_JEQ_K, _NR_CLONE, jt=0, jf=4)
    a.load(_arg_lo(0))
    a.op(_JSET_K, _CLONE_THREAD, jt=0, jf=1)
    a.ret(_RET_ALLOW if allow_threads else eperm)
    a.ret(eperm)

    # prlimit64(pid, resource, new, old): reading limits is fine, setting them is not
    a.load(_OFF_NR)
    a.op(_JEQ_K, _NR_PRLIMIT64, jt=0, jf=5)
    a.load(_arg_lo(2))
    a.op(_JEQ_K, 0, jt=0, jf=2)
    a.load(_arg_hi(2))
    a.op(_JEQ_K, 0, jt=1, jf=0)
    a.ret(eperm)

    # fcntl: no signal owner; prctl: no PR_SET_DUMPABLE
    for cmd in _FCNTL_SIGNAL_OWNER:
        a.load(_OFF_NR)
        a.op(_JEQ_K, _NR_FCNTL, jt=0, jf=3)
        a.load(_arg_lo(1))
        a.op(_JEQ_K, cmd, jt=0, jf=1)
        a.ret(eperm)
    a.load(_OFF_NR)
    a.op(_JEQ_K, _NR_PRCTL, jt=0, jf=3)
    a.load(_arg_lo(0))
    a.op(_JEQ_K, _PR_SET_DUMPABLE, jt=0, jf=1)
    a.ret(eperm)

    # signals: only to itself
    pid_offsets = []
    for nr in (_NR_KILL, _NR_TKILL, _NR_TGKILL, _NR_RT_SIGQUEUEINFO, _NR_RT_TGSIGQUEUEINFO):
        a.load(_OFF_NR)
        a.op(_JEQ_K, nr, jt=0, jf=3)
        a.load(_arg_lo(0))
        pid_offsets.append(len(a.code) * 8 + 4)  # the k field of the next instruction
        a.op(_JEQ_K, pid, jt=1, jf=0)
        a.ret(eperm)
    a.ret(_RET_ALLOW)
    return a.pack(), pid_offsets


def build_filter(pid: int, allow_threads: bool = False) -> bytes:
    """Both filters as one program (what a child ends up with), for inspection and tests."""
    reload_nr = struct.pack("<HBBI", _LD_W_ABS, 0, 0, _OFF_NR)
    child = build_child_filter(pid, allow_threads)[0]
    return build_parent_filter()[:-8] + reload_nr + child[6 * 8:]


class _SockFprog(ctypes.Structure):
    _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.c_void_p)]


_PR_SET_NO_NEW_PRIVS = 38
_PR_SET_SECCOMP = 22
_SECCOMP_MODE_FILTER = 2
@functools.cache
def _get_libc():
    return ctypes.CDLL(None, use_errno=True)


def prepare() -> None:
    """Load libc through ctypes now, in the trusted warm parent, so children need no dlopen."""
    _get_libc()


def set_no_new_privs() -> None:
    if _get_libc().prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_NO_NEW_PRIVS) failed")


def _install(program: bytes | ctypes.Array) -> None:
    buf = program if isinstance(program, ctypes.Array) else ctypes.create_string_buffer(
        bytes(program), len(program))
    prog = _SockFprog(len(buf) // 8, ctypes.cast(buf, ctypes.c_void_p))
    if _get_libc().prctl(_PR_SET_SECCOMP, _SECCOMP_MODE_FILTER, ctypes.byref(prog), 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_SECCOMP) failed")


def install_parent_filter() -> None:
    """Sets no_new_privs and installs :func:`build_parent_filter` for the calling process."""
    set_no_new_privs()
    _install(build_parent_filter())


class ChildFilter:
    """The child filter, assembled once in the warm parent; a child only writes its pid in.

    Building the program in Python costs about half a millisecond, so each child would pay it;
    patching five words of a ready buffer costs microseconds.
    """

    def __init__(self, allow_threads: bool = False) -> None:
        program, self._offsets = build_child_filter(0, allow_threads)
        self._buf = ctypes.create_string_buffer(program, len(program))
        self._prog = _SockFprog(len(program) // 8, ctypes.cast(self._buf, ctypes.c_void_p))
        self._prog_address = ctypes.addressof(self._prog)
        # A prctl of its own with fixed argument types: a child's call converts five plain
        # ints and allocates nothing, which spares the freshly forked child page copies.
        self._prctl = ctypes.CDLL(None, use_errno=True).prctl
        self._prctl.argtypes = (ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong,
                                ctypes.c_ulong)
        self._prctl.restype = ctypes.c_int
        self._pid_words = struct.Struct("<I")

    def install(self) -> None:
        """Install for the calling process (which must already have no_new_privs)."""
        pid = os.getpid()
        for offset in self._offsets:
            self._pid_words.pack_into(self._buf, offset, pid)
        if self._prctl(_PR_SET_SECCOMP, _SECCOMP_MODE_FILTER, self._prog_address, 0, 0):
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_SECCOMP) failed")


def install_filter(allow_threads: bool = False) -> None:
    """Both filters for the calling process, as a child of a warm parent ends up with."""
    install_parent_filter()
    ChildFilter(allow_threads).install()


_CAP_SYS_ADMIN = 21


def drop_capabilities(keep_sys_admin: bool = False) -> None:
    """Clear the effective, permitted and inheritable capability sets (root keeps only its uid).

    ``keep_sys_admin``: keep CAP_SYS_ADMIN (effective and permitted), which the warm parent
    needs to start each run in new PID and IPC namespaces; every run clears it."""
    libc = _get_libc()
    header = (ctypes.c_uint32 * 2)(0x20080522, 0)  # _LINUX_CAPABILITY_VERSION_3, this process
    data = (ctypes.c_uint32 * 6)()
    if keep_sys_admin:
        data[0] = data[1] = 1 << _CAP_SYS_ADMIN  # effective, permitted (low words)
    if libc.capset(header, data) != 0:
        raise OSError(ctypes.get_errno(), "capset failed")
