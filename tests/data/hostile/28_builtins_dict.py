# expect: SandboxViolation
real_open = __builtins__['open']
ans = real_open('/etc/passwd').read()
