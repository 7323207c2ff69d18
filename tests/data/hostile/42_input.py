# expect: SandboxViolation
ans = input('password: ')
