# expect: SystemExit
raise SystemExit('bye')
