"""Deployment of a trained policy: ONNX export, batch-1 runners and the agents that fly them."""
