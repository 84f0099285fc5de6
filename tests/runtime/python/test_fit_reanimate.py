"""Fitting, texture, fit records, reanimation and speech from Python, against a face rendered with known
parameters (its true feature points are the projections of the model's iBUG vertices), and against the
tools: the same fit from mm-fit, the same file format."""
import hashlib
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import reanimate as ra

SIZE = 320


@pytest.fixture(scope="module")
def scene(speech_model):
    model = ra.Model(str(speech_model))
    coeffs = model.random_coefficients(seed=11, scale=0.7, with_expression=False)
    coeffs.expression = ra.neutral_mouth(model)
    inst = model.instance(coeffs)
    base = ra.RenderParameters()
    base.rotation_rad = np.array([0.05, math.radians(15.0), 0.0])
    truth = ra.frame_vertices(inst.vertices, base, SIZE, SIZE, 0.75)
    opts = ra.RenderOptions(SIZE, SIZE, antialias=3)
    opts.background_rgb = np.array([0.35, 0.4, 0.45])
    rendered = ra.render(model, inst, truth, opts)
    image = rendered.to_rgb8()
    ids = np.array(model.ibug68_vertices)
    points = np.full((68, 2), np.nan)
    known = ids >= 0
    points[known] = rendered.vertex_image[ids[known]]
    assert known.sum() >= 60
    return model, speech_model, image, points, truth


@pytest.fixture(scope="module")
def fitted(scene):
    model, _, image, points, _ = scene
    calls = []
    result = ra.fit(model, [image], [points], progress=lambda *a: calls.append(a))
    return result, calls


def test_fit_recovers_the_pose_and_points(scene, fitted):
    _, _, _, _, truth = scene
    result, calls = fitted
    view = result.views[0]
    assert len(result.stages) >= 2 and calls, "stages ran and progress was reported"
    assert view.feature_error_px < 1.0  # px (issue 14's bound for the feature points)
    yaw_error = math.degrees(abs(view.render.rotation_rad[1] - truth.rotation_rad[1]))
    pitch_error = math.degrees(abs(view.render.rotation_rad[0] - truth.rotation_rad[0]))
    assert yaw_error < 2.0 and pitch_error < 2.0  # degrees (issue 14's pose bound)
    assert result.shape.shape == (ra.Model(str(scene[1])).num_shape,)


def test_bad_fit_arguments_are_one_line_options_errors(scene):
    model, _, image, points, _ = scene
    for call, words in [(lambda: ra.fit(model, []), "images: expected at least one image"),
                        (lambda: ra.fit(model, [image], [points, points]), "landmarks: expected one entry per image"),
                        (lambda: ra.fit(model, [image], [points[:10]]), "expected a 68 x 2 array"),
                        (lambda: ra.fit(model, [image.astype(np.float32)], [points]), "images[0]: expected"),
                        (lambda: ra.fit(model, [image], [str(scene[1]) + ".missing.pts"]), ".missing.pts")]:
        with pytest.raises(ValueError) as error:
            call()
        assert words in str(error.value) and "\n" not in str(error.value)


def test_fit_record_texture_and_file(scene, fitted, tmp_path):
    model, model_path, image, _, _ = scene
    result, _ = fitted
    texture = ra.extract_texture(model, result, [image])
    assert texture.albedo.shape == (model.num_vertices, 3)
    assert 0.2 < texture.valid.mean() < 1.0  # the visible side only
    record = ra.fit_record(result, 0, SIZE, SIZE, texture, model_path=str(model_path))
    assert record.model_sha256 == hashlib.sha256(model_path.read_bytes()).hexdigest()
    np.testing.assert_allclose(record.shape_coefficients, result.shape, rtol=1e-6)
    path = tmp_path / "fit.h5"
    ra.write_fit(record, str(path))
    back = ra.read_fit(str(path))
    np.testing.assert_array_equal(back.extracted_texture, texture.albedo)
    assert back.image_width == SIZE and back.status == "ok"


def test_fit_equals_mm_fit(scene, fitted, tmp_path, bin_dir):
    """The binding runs the tool's pipeline: mm-fit on the same image and points gives the same fit."""
    model, model_path, image, points, _ = scene
    result, _ = fitted
    image_path, landmarks_path, fit_path = tmp_path / "face.png", tmp_path / "face.json", tmp_path / "face.h5"
    ra.write_png(str(image_path), image)
    landmarks = {"format": "mm-landmarks", "version": "1.0", "image": "face.png",
                 "points": [{"id": i, "x": float(p[0]), "y": float(p[1])} for i, p in enumerate(points)
                            if np.isfinite(p).all()]}
    landmarks_path.write_text(json.dumps(landmarks))
    subprocess.run([str(bin_dir / "mm-fit"), str(image_path), "--model", str(model_path), "--landmarks",
                    str(landmarks_path), "-o", str(fit_path), "--quiet", "--pictures", str(tmp_path / "pics")],
                   check=True, stdout=subprocess.DEVNULL)
    tool = ra.read_fit(str(fit_path))
    np.testing.assert_allclose(tool.shape_coefficients, result.shape, atol=1e-4)
    np.testing.assert_allclose(tool.render.rotation_rad, result.views[0].render.rotation_rad, atol=1e-6)


def test_still_reanimation(scene, fitted):
    model, model_path, image, _, _ = scene
    result, _ = fitted
    texture = ra.extract_texture(model, result, [image])
    record = ra.fit_record(result, 0, SIZE, SIZE, texture, model_path=str(model_path))
    reanimator = ra.StillReanimator(model, record, image)
    face = reanimator.original_face_mask > 0
    assert face.mean() > 0.1
    # The fitted mouth gives back the image (its own pixels where the face was visible).
    same = reanimator.render_frame(reanimator.fitted_gamma).astype(np.int32)
    assert np.abs(same - image).mean() < 2.0  # 8-bit levels
    # An open mouth changes the face around the mouth and nothing far from the face.
    open_mouth = reanimator.render_frame(ra.expression_mouth(model, "aa")).astype(np.int32)
    changed = np.abs(open_mouth - image).max(axis=2) > 20
    assert changed[face].sum() > 100
    ys, xs = np.nonzero(face)
    far = np.ones_like(face)
    far[max(ys.min() - 20, 0):ys.max() + 20, max(xs.min() - 20, 0):xs.max() + 20] = False
    assert far.any() and not changed[far].any()


def test_speech_and_movie(scene, tmp_path):
    model = scene[0]
    speech = ra.synthesize_text("Hello world.")
    audio = speech.audio
    assert audio.sample_rate_hz == 22050 and audio.samples.dtype == np.float32
    assert 500 < audio.duration_ms < 3000
    assert len(speech.phonemes) >= 5
    assert speech.phonemes[-1].end_ms == pytest.approx(audio.duration_ms, abs=1.0)
    visemes = ra.visemes(speech.phonemes)
    labels = {v.label for v in visemes}
    assert labels & {"aa", "E", "oh", "ou", "RR", "nn", "DD"}
    trajectory = ra.speech_trajectory(model, visemes, ra.neutral_mouth(model), audio.duration_ms)
    gammas = [trajectory.at(t) for t in np.linspace(0, audio.duration_ms, 20)]
    assert all(g.shape == (model.num_expression,) for g in gammas)
    assert max(np.abs(g - gammas[0]).max() for g in gammas) > 0  # the mouth moves
    wav = tmp_path / "hello.wav"
    ra.write_wav(audio, str(wav))
    assert ra.read_wav(str(wav)).samples.size == audio.samples.size
    movie_path = tmp_path / "m.mp4"
    movie = ra.MovieWriter(str(movie_path), 64, 48, 25.0)
    with pytest.raises(ra.OptionsError):
        movie.finish(str(wav))  # no frame yet
    frame = np.zeros((48, 64, 3), dtype=np.uint8)
    for i in range(10):
        frame[:, :, 0] = 20 * i
        movie.add_frame(frame)
    movie.finish(str(wav))
    assert movie_path.stat().st_size > 1000 and movie.frames_added == 10


def test_the_speak_example_on_the_mona_lisa(speech_model, tmp_path):
    """examples/python/speak.py, the main job from Python: a painting with automatic feature points, fitted,
    saying a sentence into an MP4 with an H.264 video and an AAC sound track of the speech's length."""
    from conftest import SOURCE_ROOT
    mona = SOURCE_ROOT / "out" / "real-inputs" / "mona.png"
    if not mona.exists():
        pytest.skip("out/real-inputs/mona.png absent (tools/fetch-real-inputs.sh)")
    out = tmp_path / "mona.mp4"
    run = subprocess.run([sys.executable, str(SOURCE_ROOT / "examples" / "python" / "speak.py"), str(mona),
                          str(speech_model), "Hello, I am the Mona Lisa.", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    probe = subprocess.run(["ffprobe", "-v", "error", "-show_entries", "stream=codec_type,codec_name,duration",
                            "-of", "csv=p=0", str(out)], capture_output=True, text=True, check=True)
    streams = {line.split(",")[1]: (line.split(",")[0], float(line.split(",")[2]))
               for line in probe.stdout.split()}
    assert streams["video"][0] == "h264" and streams["audio"][0] == "aac"
    speech = ra.synthesize_text("Hello, I am the Mona Lisa.")
    assert abs(streams["video"][1] - speech.audio.duration_ms / 1000) <= 1 / 25 + 1e-6  # within one frame
    assert abs(streams["audio"][1] - speech.audio.duration_ms / 1000) <= 0.05
