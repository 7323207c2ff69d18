# expect: MemoryError
# timeout_s: 30 (touching 512 MB takes seconds on a busy machine)
chunks = []
while True:
    chunks.append(bytearray(10**8))
