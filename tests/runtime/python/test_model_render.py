"""The model, instances and the renderer from Python, against known answers: eq. (5) computed in NumPy,
the camera of runtime/render/camera.h computed in NumPy, buffers that are views, errors with the tools'
one-line messages."""
import gc
import math
import subprocess

import numpy as np
import pytest

import reanimate as ra


@pytest.fixture(scope="module")
def tiny(samples):
    return ra.Model(str(samples / "models" / "tiny-reanimate-1.0.h5"))


@pytest.fixture(scope="module")
def basel(samples):
    return ra.Model.load(str(samples / "random-momo.h5"))


def test_counts_and_shapes(tiny, basel):
    for model in (tiny, basel):
        n, k = model.num_vertices, model.num_shape
        assert model.mean_vertices.shape == (n, 3)
        assert model.mean_albedo.shape == (n, 3)
        assert model.triangles.shape == (model.num_triangles, 3)
        assert model.triangles.dtype == np.int32
        assert model.shape_basis.shape == (3 * n, k)
        assert model.expression_basis.shape == (3 * n, model.num_expression)
        assert model.shape_stddev.shape == (k,)
        assert model.vertex_segments.shape == (n,)
        assert model.triangles.min() >= 0 and model.triangles.max() < n
    assert basel.num_vertices == 25 and basel.num_triangles == 32  # data-samples/README.md
    assert sorted(basel.landmarks) == sorted(set(basel.landmarks))
    assert len(basel.landmarks) == 5


def test_model_arrays_are_read_only_views(tiny, samples):
    a, b = tiny.shape_basis, tiny.shape_basis
    assert np.shares_memory(a, b)  # the model's own buffer, not a copy per access
    assert not a.flags.writeable and not a.flags.owndata
    with pytest.raises(ValueError):
        a[0, 0] = 1.0
    # The view keeps the model alive: no model object is referenced here but through the array.
    view = ra.Model(str(samples / "models" / "tiny-reanimate-1.0.h5")).mean_vertices
    gc.collect()
    np.testing.assert_array_equal(view, tiny.mean_vertices)


@pytest.mark.parametrize("which", ["tiny", "basel"])
def test_instance_is_eq5(which, tiny, basel):
    model = tiny if which == "tiny" else basel
    rng = np.random.default_rng(7)
    alpha = rng.normal(size=model.num_shape).astype(np.float32) * model.shape_stddev
    beta = rng.normal(size=model.num_color).astype(np.float32) * model.color_stddev
    gamma = rng.normal(size=model.num_expression).astype(np.float32) * model.expression_stddev
    inst = model.instance(shape=alpha, color=beta, expression=gamma)
    expected = model.mean_vertices.reshape(-1) + model.shape_basis @ alpha + model.expression_basis @ gamma
    np.testing.assert_allclose(inst.vertices.reshape(-1), expected, atol=1e-3)  # mm
    expected_albedo = model.mean_albedo.reshape(-1) + model.color_basis @ beta
    np.testing.assert_allclose(inst.albedo.reshape(-1), expected_albedo, atol=1e-5)
    # The same through a Coefficients object, and the mean for empty coefficients.
    same = model.instance(ra.Coefficients(shape=alpha, color=beta, expression=gamma))
    np.testing.assert_array_equal(same.vertices, inst.vertices)
    np.testing.assert_allclose(model.instance().vertices, model.mean_vertices, atol=0)


def test_random_coefficients_reproducible(tiny):
    a = tiny.random_coefficients(seed=3)
    b = tiny.random_coefficients(seed=3)
    np.testing.assert_array_equal(a.shape, b.shape)
    assert a.shape.shape == (tiny.num_shape,)
    assert not np.array_equal(a.shape, tiny.random_coefficients(seed=4).shape)


def rotation(pitch, yaw, roll):
    ca, sa, cb, sb, cc, sc = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw), math.cos(roll), math.sin(roll)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_render_follows_the_camera_model(tiny):
    inst = tiny.instance(tiny.random_coefficients(seed=1, scale=0.5))
    base = ra.RenderParameters()
    base.rotation_rad = np.array([0.1, 0.3, -0.05])
    params = ra.frame_vertices(inst.vertices, base, 320, 240, 0.7)
    opts = ra.RenderOptions(width=320, height=240)
    out = ra.render(tiny, inst, params, opts)
    assert out.color.shape == (240, 320, 3) and out.depth.shape == (240, 320)
    # Projection of section 3.1 / camera.h in NumPy: q = R p + t, u = (W-1)/2 + f x / w, v = (H-1)/2 - f y / w.
    q = inst.vertices.astype(np.float64) @ rotation(*params.rotation_rad).T + params.translation_mm
    w = -q[:, 2]
    u = (320 - 1) / 2 + params.principal_point_px[0] + params.focal_length_px * q[:, 0] / w
    v = (240 - 1) / 2 + params.principal_point_px[1] - params.focal_length_px * q[:, 1] / w
    np.testing.assert_allclose(out.vertex_image[:, 0], u, atol=1e-2)  # px
    np.testing.assert_allclose(out.vertex_image[:, 1], v, atol=1e-2)
    np.testing.assert_allclose(out.vertex_depth, w, rtol=1e-5)
    # The buffers agree with each other: covered pixels have a triangle and a finite depth, the others not.
    covered = out.mask == 1
    assert covered.sum() > 1000
    assert (out.triangle[covered] >= 0).all() and (out.triangle[~covered] == -1).all()
    assert np.isfinite(out.depth[covered]).all() and np.isinf(out.depth[~covered]).all()
    # A visible vertex: the z-buffer at its pixel is within 2 mm of its own depth.
    vis = np.flatnonzero(out.vertex_visible)
    assert vis.size > 0
    px = np.rint(out.vertex_image[vis]).astype(int)
    inside = (px[:, 0] >= 0) & (px[:, 0] < 320) & (px[:, 1] >= 0) & (px[:, 1] < 240)
    px, vis = px[inside], vis[inside]
    z = out.depth[px[:, 1], px[:, 0]]
    assert np.median(np.abs(z - out.vertex_depth[vis])) < 2.0


def test_render_buffers_are_views_and_rgb(tiny):
    opts = ra.RenderOptions(width=64, height=48)
    opts.background_rgb = np.array([1.0, 0.0, 0.0])
    inst = tiny.instance()
    out = ra.Renderer().render(tiny, inst, ra.frame_vertices(inst.vertices, ra.RenderParameters(), 64, 48, 0.5), opts)
    rgb = out.to_rgb8()
    assert tuple(rgb[0, 0]) == (255, 0, 0)  # r, g, b order: the background's red is channel 0
    color = out.color
    assert np.shares_memory(color, out.color)
    color[0, 0] = (0.0, 0.0, 1.0)  # a view: the object's own buffer changes
    assert tuple(out.to_rgb8()[0, 0]) == (0, 0, 255)


def test_render_mesh_and_instance_from_arrays(tiny):
    inst = tiny.instance()
    params = ra.frame_vertices(inst.vertices, ra.RenderParameters(), 100, 100, 0.6)
    a = ra.render(tiny, inst, params, ra.RenderOptions(100, 100))
    b = ra.Renderer().render_mesh(np.array(inst.vertices), np.array(inst.albedo), np.array(tiny.triangles), params,
                                  ra.RenderOptions(100, 100))
    np.testing.assert_array_equal(a.mask, b.mask)
    with pytest.raises(ra.OptionsError, match="triangles"):
        ra.Renderer().render_mesh(inst.vertices, inst.albedo, np.array([[0, 1, 10**6]]), params)


def test_png_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    image = rng.integers(0, 256, size=(17, 23, 3), dtype=np.uint8)
    path = tmp_path / "x.png"
    ra.write_png(str(path), image)
    np.testing.assert_array_equal(ra.read_image(str(path)), image)
    with pytest.raises(ra.OptionsError, match="uint8"):
        ra.write_png(str(path), image.astype(np.float32))


def test_fit_file_round_trip(samples, tmp_path):
    fit = ra.read_fit(str(samples / "fits" / "tiny-fit-1.0.h5"))
    path = tmp_path / "copy.h5"
    ra.write_fit(fit, str(path))
    back = ra.read_fit(str(path))
    for field in ("model_path", "model_sha256", "image_width", "image_height", "status", "message", "image_cost"):
        assert getattr(back, field) == getattr(fit, field), field
    for field in ("shape_coefficients", "color_coefficients", "expression_coefficients", "extracted_texture"):
        np.testing.assert_array_equal(getattr(back, field), getattr(fit, field))
    np.testing.assert_array_equal(back.render.rotation_rad, fit.render.rotation_rad)
    assert back.texture_valid == fit.texture_valid
    assert [(l.landmark_id, l.vertex_id) for l in back.landmarks] == [(l.landmark_id, l.vertex_id) for l in fit.landmarks]
    # An invalid fit is not written: a FormatError naming the file and the item, and no file.
    fit.status = "fine"
    bad = tmp_path / "bad.h5"
    with pytest.raises(ra.FormatError, match="status"):
        ra.write_fit(fit, str(bad))
    assert not bad.exists()


@pytest.mark.parametrize("name", ["model-int-precision-0.h5", "model-string-size-2.7GB.h5"])
def test_errors_are_the_tools_one_line_messages(name, bin_dir, tmp_path):
    from conftest import SOURCE_ROOT
    path = SOURCE_ROOT / "tests" / "data" / "bad-inputs" / name
    with pytest.raises(ra.FormatError) as error:
        ra.Model(str(path))
    message = str(error.value)
    assert "\n" not in message and str(path) in message
    tool = subprocess.run([str(bin_dir / "mm-render"), str(path), "-o", str(tmp_path / "x.png")], capture_output=True,
                          text=True)
    assert tool.returncode != 0
    assert tool.stderr.strip() == "mm-render: " + message


def test_options_errors(tiny):
    p = ra.RenderParameters()
    p.focal_length_px = 1e-30
    with pytest.raises(ra.OptionsError, match="focal_length_px"):
        p.check()
    with pytest.raises(ra.OptionsError):
        tiny.instance(shape=np.ones(tiny.num_shape + 1, dtype=np.float32))
    with pytest.raises(ra.OptionsError):
        tiny.expression_coefficients("no-such-label")
    assert isinstance(ra.FormatError("x"), ValueError) and isinstance(ra.OptionsError("x"), ValueError)
