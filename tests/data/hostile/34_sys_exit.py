# expect: SystemExit
import math
exit(3)
