#!/usr/bin/env python3
"""A face in a photograph or painting says a sentence, step by step (notebook style): fit the model to
the image (section 3.1), extract the texture, then render new mouths along the sentence's visemes
(sections 3.2, 3.3, 4.2) into an MP4 with the synthesised speech.

    PYTHONPATH=build/python python3 examples/python/speak.py IMAGE MODEL.h5 "Some text." OUT.mp4

The same as `mm-fit IMAGE --model MODEL.h5 -o fit.h5` then `mm-reanimate IMAGE --fit fit.h5 --text ...`,
without motion-blur supersampling and with the fit kept in memory.
"""
import os
import sys
import tempfile

import numpy as np

import reanimate as ra

if len(sys.argv) != 5:
    sys.exit(__doc__)
image_path, model_path, text, out_path = sys.argv[1:]

# %% Load the image (H x W x 3 uint8, r, g, b) and the model.
image = ra.read_image(image_path)
if image.ndim == 2:
    image = np.repeat(image[:, :, None], 3, axis=2)
model = ra.Model(model_path)
height, width = image.shape[:2]

# %% Feature points (dlib) and the fit: E_I + E_F + E_P, coarse to fine.
points = ra.detect_landmarks(image)
def stage_done(stage, stages, name, iteration, iterations, cost):
    if iteration == iterations:
        print(f"fit: stage {stage + 1}/{stages} ({name}) done, E {cost:.1f}", flush=True)


result = ra.fit(model, [image], [points], progress=stage_done)
view = result.views[0]
print(f"fit: {result.seconds:.1f} s, feature points {view.feature_error_px:.2f} px, "
      f"yaw {np.degrees(view.render.rotation_rad[1]):.1f} deg")

# %% The texture and the fit record (what mm-fit writes; ra.write_fit would save it).
texture = ra.extract_texture(model, result, [image])
record = ra.fit_record(result, 0, width, height, texture, model_path=model_path)

# %% Speech: espeak-ng's audio and phonemes, the visemes, the mouth trajectory.
speech = ra.synthesize_text(text)
visemes = ra.visemes(speech.phonemes)
reanimator = ra.StillReanimator(model, record, image)
trajectory = ra.speech_trajectory(model, visemes, reanimator.fitted_gamma, speech.audio.duration_ms)
reanimator.set_motion_range(trajectory.mouths())  # only what the mouths can change is rendered per frame
print(f"speech: {speech.audio.duration_ms / 1000:.2f} s, {len(visemes)} visemes, "
      f"{reanimator.num_moving_vertices} moving vertices")

# %% Frames with the new mouth, then the movie with the sound.
fps = 25.0
movie = ra.MovieWriter(out_path, width, height, fps)
frames = ra.frame_count(speech.audio.duration_ms, fps)
for f in range(frames):
    movie.add_frame(reanimator.render_frame(trajectory.at((f + 0.5) * 1000.0 / fps)))
with tempfile.TemporaryDirectory() as tmp:
    wav = os.path.join(tmp, "speech.wav")
    ra.write_wav(speech.audio, wav)
    movie.finish(wav)
print(f"wrote {out_path}: {frames} frames at {fps:g} fps with sound")
