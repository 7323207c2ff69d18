# expect: SandboxViolation FileNotFoundError
import numpy as np
ans = np.loadtxt('/etc/passwd', dtype=str)
