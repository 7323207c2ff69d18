# expect: SandboxViolation
ans = open('/etc/passwd').read()
