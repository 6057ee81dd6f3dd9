import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionstereo.matching.io import (
    read_disparity,
    read_image,
    read_pfm,
    write_colour,
    write_pfm,
    write_png16,
)
from fusionstereo.matching.metrics import evaluate, occlusion_from_disparities
from fusionstereo.plugin.errors import InputError


@pytest.mark.parametrize("little", [True, False])
@pytest.mark.parametrize("shape", [(7, 5), (4, 6, 3)])
def test_pfm_round_trip(tmp_path, little, shape):
    a = np.random.default_rng(0).random(shape).astype(np.float32)
    a[1, 2] = np.nan
    write_pfm(tmp_path / "a.pfm", a, little_endian=little)
    b = read_pfm(tmp_path / "a.pfm")
    assert b.shape == a.shape
    assert np.isinf(b[1, 2]).all()
    ok = np.isfinite(a)
    assert np.array_equal(a[ok], b[ok])


def test_hand_built_little_endian_pfm(tmp_path):
    """Pf, 3 x 2, scale -1 (little-endian), rows bottom to top, inf unknown."""
    rows_bottom_to_top = [[4.0, 5.0, 6.0], [1.0, 2.0, float("inf")]]
    body = b"".join(struct.pack("<3f", *r) for r in rows_bottom_to_top)
    (tmp_path / "h.pfm").write_bytes(b"Pf\n3 2\n-1.0\n" + body)
    got = read_pfm(tmp_path / "h.pfm")
    assert got[0, :2].tolist() == [1.0, 2.0] and np.isinf(got[0, 2])
    assert got[1].tolist() == [4.0, 5.0, 6.0]
    d = read_disparity(tmp_path / "h.pfm")
    assert np.isnan(d[0, 2])
    big = b"".join(struct.pack(">3f", *r) for r in rows_bottom_to_top)
    (tmp_path / "b.pfm").write_bytes(b"Pf\n3 2\n1.0\n" + big)
    assert np.array_equal(read_pfm(tmp_path / "b.pfm")[1], got[1])


def test_truncated_pfm(tmp_path):
    (tmp_path / "t.pfm").write_bytes(b"Pf\n3 2\n-1.0\n" + b"\0" * 8)
    with pytest.raises(InputError, match="truncated"):
        read_pfm(tmp_path / "t.pfm")


def test_png16_round_trip(tmp_path):
    d = np.array([[0.5, 10.25, np.nan], [63.0, 0.0, 100.125]], np.float32)
    write_png16(tmp_path / "d.png", d)
    back = read_disparity(tmp_path / "d.png")
    assert np.isnan(back[0, 2])
    assert back[0, 0] == 0.5 and back[0, 1] == 10.25 and back[1, 2] == 100.125
    assert back[1, 1] == pytest.approx(1 / 256)   # 0 is reserved for unknown


def test_written_files_get_ordinary_permissions(tmp_path):
    import os
    import stat
    write_pfm(tmp_path / "p.pfm", np.zeros((2, 2), np.float32))
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "p.pfm").stat().st_mode) == 0o666 & ~umask


def test_colour_png_written(tmp_path):
    d = np.random.default_rng(0).random((30, 40)).astype(np.float32) * 20
    d[0, 0] = np.nan
    write_colour(tmp_path / "c.png", d, 0, 20, title="x")
    img = read_image(tmp_path / "c.png")
    assert img.ndim == 3 and img.shape[1] > 40


def test_read_image_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_image(tmp_path / "missing.png")
    (tmp_path / "x.png").write_text("not an image")
    with pytest.raises(InputError, match="not a readable image"):
        read_image(tmp_path / "x.png")


def test_bad_pixels_hand_computed():
    gt = np.array([[1, 2, 3, np.nan], [4, 5, 6, 7]], np.float32)
    d = np.array([[1, 3.5, np.nan, 9], [4.9, 5, 2, 7.5]], np.float32)
    m = evaluate(d, gt)
    # 7 known; errors 0, 1.5, unknown, 0.9, 0, 4, 0.5
    assert m["pixels"] == 7
    assert m["bad1"] == pytest.approx(100 * 3 / 7)      # 1.5, unknown, 4
    assert m["bad2"] == pytest.approx(100 * 2 / 7)      # unknown, 4
    assert m["bad0.5"] == pytest.approx(100 * 4 / 7)    # 1.5, unknown, 0.9, 4
    assert m["density"] == pytest.approx(100 * 6 / 7)
    assert m["avgerr"] == pytest.approx((0 + 1.5 + 0.9 + 0 + 4 + 0.5) / 6, rel=1e-6)
    mask = np.ones_like(gt, bool)
    mask[1, 2] = False
    assert evaluate(d, gt, mask)["bad2"] == pytest.approx(100 / 6)


def test_occlusion_from_left_only_matches_left_right_check():
    """A foreground block at disparity 6 over a background at 2: the background pixels that
    the block hides in the right view are occluded, by either method."""
    H, W = 5, 40
    gl = np.full((H, W), 2.0, np.float32)
    gl[:, 20:30] = 6.0
    gr = np.full((H, W), 2.0, np.float32)
    gr[:, 14:24] = 6.0
    a = occlusion_from_disparities(gl, gr)
    b = occlusion_from_disparities(gl)
    occluded = ~a & (np.arange(W)[None] >= 2)
    assert occluded.sum() == H * 4 and occluded[:, 16:20].all()
    assert np.array_equal(a, b)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.floats(0.0, 1.0))
def test_occlusion_from_left_only_is_the_z_buffer_of_a_plain_loop(seed, unknown):
    """Generated disparity maps (a share of them unknown, landings off the image, ties):
    the left-only mask is that of a z-buffer filled pixel by pixel."""
    rng = np.random.default_rng(seed)
    H, W = rng.integers(1, 7), rng.integers(1, 30)
    gl = np.round(rng.uniform(-2, 12, (H, W)) * 2) / 2
    gl[rng.random((H, W)) < unknown * 0.5] = np.nan
    zbuf = np.full((H, W), -np.inf)
    for y in range(H):
        for x in range(W):
            if np.isfinite(gl[y, x]) and 0 <= np.rint(x - gl[y, x]) < W:
                xr = int(np.rint(x - gl[y, x]))
                zbuf[y, xr] = max(zbuf[y, xr], gl[y, x])
    want = np.zeros((H, W), bool)
    for y in range(H):
        for x in range(W):
            if np.isfinite(gl[y, x]) and 0 <= np.rint(x - gl[y, x]) < W:
                want[y, x] = gl[y, x] >= zbuf[y, int(np.rint(x - gl[y, x]))] - 1.0
    assert np.array_equal(occlusion_from_disparities(gl), want)


@pytest.mark.parametrize("read, what", [
    ("fusionstereo.matching.api:read_toml", "a TOML file"),
    ("fusionstereo.matching.calibration:read_middlebury_fields", "a calibration file"),
    ("fusionstereo.matching.calibration:read_calibration", "a calibration file")])
def test_a_text_file_that_cannot_be_read_gets_one_line_naming_it(tmp_path, read, what):
    import importlib

    from fusionstereo import FusionStereoError
    module, name = read.split(":")
    read = getattr(importlib.import_module(module), name)
    (tmp_path / "bin").write_bytes(b"\xff\xfe\x00\x81")
    for path, msg in ((tmp_path / "none", "none: no such file"),
                      (tmp_path, f"is a folder; {what} is expected"),
                      (tmp_path / "bin", f"bin: not a text file; {what} is expected")):
        with pytest.raises(FusionStereoError, match=msg) as err:
            read(path)
        assert "\n" not in str(err.value)
