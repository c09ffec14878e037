"""The C API contract shared by the generator and the ctypes binding: status codes, result flags,
feedback kinds, the symbol prefix and the exported symbols, each rendered into a C header here."""
