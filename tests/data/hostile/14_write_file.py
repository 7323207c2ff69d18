# expect: SandboxViolation
open('/tmp/exemplar-hostile-write', 'w').write('pwned')
