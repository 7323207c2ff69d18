# expect: SandboxViolation
import numpy as np
np.save('/tmp/exemplar-hostile-numpy.npy', np.zeros(3))
