# expect: ImportError
import sys
sys.setrecursionlimit(10**6)
