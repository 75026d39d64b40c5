"""The output stage: frames as EXR (linear, with metadata) and PNG (sRGB), and the MP4 (PyAV)."""
