"""Training of LDP (torch). Not part of the runtime: nothing here is imported by the
numpy/onnxruntime inference path or the Blender add-on."""
