"""Inference runtime of LDP: ONNX model files run by onnxruntime, numpy only (no torch)."""
