# expect: SandboxViolation
breakpoint()
