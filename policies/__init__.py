"""Shipped policies (ONNX files with their training record); data only."""
