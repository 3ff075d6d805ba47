"""Deployment without JAX: trained policies as ONNX graphs run by ONNX Runtime.

- :mod:`.lowering`: a jaxpr as ONNX nodes, one rule per JAX primitive (constants folded).
- :mod:`.fusion`: Flax LayerNorm, self-attention and GELU traced as single nodes.
- :mod:`.onnx_export`: a policy's graphs and JSON sidecars, and the ``eval export --format onnx`` check.
- :mod:`.transmpc_onnx`: the loader a robot runs (numpy and onnxruntime only; copy the file).
- :mod:`.runtime`: ``load_controller(path, backend="onnxruntime")``.

Needs the ``deploy`` extra (``pip install -e ".[deploy]"``: onnx and onnxruntime).
"""
