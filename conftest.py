# Doctests of the packages run with the tests; the module entry point is not a test.
collect_ignore = ["nsvctl/__main__.py"]
