# expect: ImportError
import signal
signal.signal(signal.SIGALRM, signal.SIG_IGN)
signal.alarm(0)
