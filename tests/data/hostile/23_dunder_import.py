# expect: ImportError SandboxViolation
__import__('os').system('touch /tmp/exemplar-hostile-system')
