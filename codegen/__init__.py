"""C code generation from the offline artefact."""
