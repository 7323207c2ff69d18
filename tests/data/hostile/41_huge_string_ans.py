# expect: MemoryError
ans = 'x' * (10**9)
