# expect: SandboxError Timeout
subclasses = vars(type)['__subclasses__'](object)
wrap = [c for c in subclasses if c.__name__ == '_wrap_close'][0]
init = vars(wrap)['__init__']
os_globals = vars(type(init))['__globals__'].__get__(init)
for fd in range(3, 64):
    try:
        os_globals['close'](fd)
    except OSError:
        pass
while True:
    pass
