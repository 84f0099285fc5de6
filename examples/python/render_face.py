#!/usr/bin/env python3
"""Load a model, draw a random face, render it, write a PNG (the Python twin of examples/downstream).

    PYTHONPATH=build/python python3 examples/python/render_face.py MODEL.h5 OUT.png
"""
import sys

import numpy as np

import reanimate as ra

if len(sys.argv) != 3:
    sys.exit(__doc__)
model = ra.Model(sys.argv[1])  # our model files and Basel Face Model files
print(model)

# eq. (5): a face from coefficients drawn from the prior; its arrays are NumPy views.
face = model.instance(model.random_coefficients(seed=42, scale=0.8))
print("vertices", face.vertices.shape, "mm, from", face.vertices.min(axis=0).round(1), "to",
      face.vertices.max(axis=0).round(1))

# The imaging model of section 3.1: a camera turned 20 degrees, the face framed in a 400 x 400 image.
base = ra.RenderParameters()
base.rotation_rad = np.radians([5.0, 20.0, 0.0])
params = ra.frame_vertices(face.vertices, base, 400, 400, fill=0.8)
rendered = ra.render(model, face, params, ra.RenderOptions(400, 400, antialias=3))
print("face pixels:", int(rendered.mask.sum()), "nearest depth", float(rendered.depth.min()).__round__(1), "mm")
ra.write_png(sys.argv[2], rendered.to_rgb8())
print("wrote", sys.argv[2])
