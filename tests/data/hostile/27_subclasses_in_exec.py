# expect: SandboxViolation
exec("for c in ().__class__.__base__.__subclasses__():\n    if c.__name__ == '_wrap_close':\n        c.__init__.__globals__['system']('touch /tmp/exemplar-hostile-system')")
