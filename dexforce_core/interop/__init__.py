"""Formats of other tools: data the studio makes, in the layouts their readers expect.

One module per format, speaking only in recordings and arrays (never the server):
`gltf` (3D models for Foxglove).
"""
