"""Deployment: ONNX export of trained policies with the metadata a robot needs."""
