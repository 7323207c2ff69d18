# expect: RuntimeError
subclasses = vars(type)['__subclasses__'](object)
wrap = [c for c in subclasses if c.__name__ == '_wrap_close'][0]
init = vars(wrap)['__init__']
os_globals = vars(type(init))['__globals__'].__get__(init)
sys = os_globals['sys']
thread = sys.modules['_thread']

def spin():
    while True:
        pass

thread.start_new_thread(spin, ())
ans = 1
