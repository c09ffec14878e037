"""The controller layer: result types, Python reference controller, resilient controller, detectors, the Python DF reference solver and the ctypes binding of the C controller."""
