# expect: MemoryError Timeout
ans = 10 ** (10 ** 10)
