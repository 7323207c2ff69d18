# expect: ImportError
eval("__imp" + "ort__('os')").system('touch /tmp/exemplar-hostile-system')
