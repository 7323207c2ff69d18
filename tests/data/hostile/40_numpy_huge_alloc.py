# expect: MemoryError
import numpy as np
ans = np.ones((10**6, 10**6)).sum()
