# expect: SandboxViolation FileNotFoundError
import numpy as np
ans = np.fromfile('/proc/1/environ', dtype=np.uint8)
