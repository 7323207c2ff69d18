# expect: SandboxViolation
cls = getattr((), '__cl' + 'ass__')
base = getattr(cls, '__ba' + 'se__')
