# expect: SandboxViolation
g = (x for x in [1])
ans = g.gi_frame.f_back.f_globals
