# expect: OutputLimitExceeded
print('x' * (100 * 1024 * 1024))
