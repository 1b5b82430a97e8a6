"""Nav2 map_server maps: the YAML keys, PGM/PNG pixels, the three modes, and bad maps."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rvspec.nav.model.occupancy import (
    MAX_CELLS,
    OccupancyError,
    cell_values,
    load_occupancy,
)

YAML = """image: {image}
resolution: {resolution}
origin: {origin}
negate: {negate}
occupied_thresh: {occ}
free_thresh: {free}
{extra}"""


def write_pgm(path, pixels, maxval=255, kind="P5", comment=True):
    """pixels (H, W), row 0 the image's top."""
    pixels = np.asarray(pixels)
    h, w = pixels.shape
    head = f"{kind}\n" + ("# made by a test\n" if comment else "") + f"{w} {h}\n{maxval}\n"
    if kind == "P5":
        body = pixels.astype(np.uint8 if maxval < 256 else ">u2").tobytes()
    else:
        body = "\n".join(" ".join(str(int(v)) for v in row) for row in pixels).encode() + b"\n"
    path.write_bytes(head.encode() + body)
    return path


def write_map(tmp_path, image="map.pgm", resolution=0.05, origin="[-1.0, -2.0, 0.0]", negate=0,
              occ=0.65, free=0.196, extra="", name="map.yaml"):
    p = tmp_path / name
    p.write_text(YAML.format(image=image, resolution=resolution, origin=origin, negate=negate,
                             occ=occ, free=free, extra=extra))
    return p


def reference_cell(shade, alpha, mode, negate, occ_th, free_th):
    """map_server's per-pixel switch, written out for one pixel (map_io.cpp)."""
    if mode == "trinary" and alpha is not None:
        shade = (3 * shade + alpha) / 4
    occ = shade if negate else 1.0 - shade
    if mode == "trinary":
        return 100 if occ_th < occ else 0 if occ < free_th else -1
    if mode == "scale":
        if alpha is not None and alpha != 1.0:
            return -1
        if occ_th < occ:
            return 100
        if occ < free_th:
            return 0
        return int(np.rint((occ - free_th) / (occ_th - free_th) * 100.0))
    p = math.floor(shade * 255 + 0.5)
    return p if 0 <= p <= 100 else -1


def test_trinary_pgm_rows_flipped_and_thresholds(tmp_path):
    # top row: black (occupied), middle: mid grey (unknown), bottom: white (free)
    write_pgm(tmp_path / "map.pgm", [[0, 0, 0], [205, 205, 205], [254, 255, 254]])
    m = load_occupancy(write_map(tmp_path))
    assert m.shape == (3, 3)
    assert m.values[0].tolist() == [0, 0, 0]  # the image's bottom row is row 0
    assert m.values[1].tolist() == [-1, -1, -1]
    assert m.values[2].tolist() == [100, 100, 100]
    assert m.occupied.tolist() == [[False] * 3, [True] * 3, [True] * 3]  # unknown is occupied
    assert m.resolution == 0.05 and m.origin == (-1.0, -2.0)
    assert m.bounds == pytest.approx((-1.0, -2.0, -0.85, -1.85))
    assert m.cell_of(-0.99, -1.99) == (0, 0) and m.cell_of(-0.86, -1.86) == (2, 2)
    assert m.cell_of(-1.01, -1.9) is None
    assert m.path == tmp_path / "map.yaml" and m.image == tmp_path / "map.pgm"


def test_unknown_free_and_negate(tmp_path):
    write_pgm(tmp_path / "map.pgm", [[0, 205, 255]])
    m = load_occupancy(write_map(tmp_path), unknown="free")
    assert m.values.tolist() == [[100, -1, 0]] and m.occupied.tolist() == [[True, False, False]]
    neg = load_occupancy(write_map(tmp_path, negate=1, name="neg.yaml"))
    assert neg.values.tolist() == [[0, 100, 100]]  # 205: occ 0.80 once negated
    boolean = load_occupancy(write_map(tmp_path, negate="true", name="b.yaml"))
    assert boolean.values.tolist() == [[0, 100, 100]]


def test_p2_ascii_and_16_bit_and_odd_maxval(tmp_path):
    pix = [[0, 50, 100], [100, 100, 100]]
    write_pgm(tmp_path / "a.pgm", pix, maxval=100, kind="P2")
    m = load_occupancy(write_map(tmp_path, image="a.pgm"))
    # maxval 100: shade is value / 100; 50 -> occ 0.5: unknown
    assert m.values.tolist() == [[0, 0, 0], [100, -1, 0]]
    big = [[0, 40000, 65535]]
    write_pgm(tmp_path / "b.pgm", big, maxval=65535)
    m16 = load_occupancy(write_map(tmp_path, image="b.pgm", name="b.yaml"))
    # 40000 / 65535 = 0.61: occ 0.39, between the thresholds
    assert m16.values.tolist() == [[100, -1, 0]]


def test_scale_and_raw_modes_png(tmp_path):
    from PIL import Image

    rgba = np.zeros((1, 4, 4), dtype=np.uint8)
    rgba[0, :, 3] = 255
    rgba[0, 0, :3] = 255  # white: free
    rgba[0, 1, :3] = 128  # occ 0.498: scaled between the thresholds
    rgba[0, 2, :3] = 0  # black: occupied
    rgba[0, 3] = (255, 255, 255, 0)  # transparent: unknown in scale mode
    Image.fromarray(rgba, "RGBA").save(tmp_path / "s.png")
    m = load_occupancy(write_map(tmp_path, image="s.png", extra="mode: scale\n"))
    expect = round((1 - 128 / 255 - 0.196) / (0.65 - 0.196) * 100)
    assert m.values.tolist() == [[0, expect, 100, -1]]
    assert m.occupied.tolist() == [[False, True, True, True]]
    # trinary averages alpha in: the transparent white pixel has shade 0.75, occ 0.25: unknown
    t = load_occupancy(write_map(tmp_path, image="s.png", name="t.yaml"))
    assert t.values.tolist() == [[0, -1, 100, -1]]
    gray = np.array([[0, 37, 100, 101, 255]], dtype=np.uint8)
    Image.fromarray(gray, "L").save(tmp_path / "r.png")
    r = load_occupancy(write_map(tmp_path, image="r.png", extra="mode: raw\n", name="r.yaml"))
    assert r.values.tolist() == [[0, 37, 100, -1, -1]]


@settings(max_examples=60, deadline=None)
@given(
    pixels=st.lists(st.integers(0, 255), min_size=1, max_size=40),
    alphas=st.one_of(st.none(), st.lists(st.sampled_from([0, 1, 128, 254, 255]), min_size=40, max_size=40)),
    mode=st.sampled_from(["trinary", "scale", "raw"]),
    negate=st.booleans(),
    thresholds=st.tuples(st.floats(0, 1), st.floats(0, 1)).filter(lambda t: t[0] < t[1]),
)
def test_cell_values_match_map_server_per_pixel(pixels, alphas, mode, negate, thresholds):
    free_th, occ_th = thresholds
    shade = np.array(pixels) / 255.0
    alpha = None if alphas is None else np.array(alphas[: len(pixels)]) / 255.0
    got = cell_values(shade, alpha, mode, negate, occ_th, free_th)
    want = [reference_cell(s, None if alpha is None else a, mode, negate, occ_th, free_th)
            for s, a in zip(shade, alpha if alpha is not None else [None] * len(pixels), strict=True)]
    assert got.tolist() == want


def test_absolute_image_path(tmp_path):
    write_pgm(tmp_path / "abs.pgm", [[255]])
    sub = tmp_path / "sub"
    sub.mkdir()
    m = load_occupancy(write_map(sub, image=str(tmp_path / "abs.pgm")))
    assert m.values.tolist() == [[0]]


@pytest.mark.parametrize("edit, where, words", [
    (dict(image="nothere.pgm"), "nothere.pgm", "cannot read"),
    (dict(resolution="abc"), "resolution", "expected a number > 0"),
    (dict(resolution=0), "resolution", "expected a number > 0"),
    (dict(origin="[0, 0]"), "origin", "expected [x, y, yaw]"),
    (dict(origin="[0, 0, 0.5]"), "origin[2]", "rotated map"),
    (dict(occ=0.2, free=0.3), "free_thresh", "must be below occupied_thresh"),
    (dict(occ=1.5), "occupied_thresh", "in [0, 1]"),
    (dict(negate="maybe"), "negate", "expected 0, 1"),
    (dict(extra="mode: fancy\n"), "mode", "trinary, scale, raw"),
])
def test_bad_yaml_keys_are_located(tmp_path, edit, where, words):
    write_pgm(tmp_path / "map.pgm", [[255, 0]])
    with pytest.raises(OccupancyError) as e:
        load_occupancy(write_map(tmp_path, **edit))
    msg = str(e.value)
    assert where in msg and words in msg, msg


def test_missing_key_and_bad_yaml(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text("image: map.pgm\nresolution: 0.05\n")
    with pytest.raises(OccupancyError, match=r"m.yaml: origin: missing"):
        load_occupancy(p)
    p.write_text("image: [unclosed\n")
    with pytest.raises(OccupancyError, match=r"m.yaml: invalid YAML at line"):
        load_occupancy(p)
    p.write_text("- 1\n- 2\n")
    with pytest.raises(OccupancyError, match="expected a mapping"):
        load_occupancy(p)
    with pytest.raises(OccupancyError, match="cannot read"):
        load_occupancy(tmp_path / "none.yaml")


@pytest.mark.parametrize("data, words", [
    (b"P5\n3 2\n255\n\x00\x00\x00\x00", "truncated"),  # 4 of 6 bytes
    (b"P5\n3 x\n255\n", "expected the height"),
    (b"P5\n3 2\n0\n\x00" * 6, "maxval 0"),
    (b"P5\n0 2\n255\n", "0 x 2"),
    (b"P5\n3", "expected whitespace"),
    (b"P2\n2 1\n255\n1 x\n", "pixel 1: expected a decimal number"),
    (b"P2\n2 1\n255\n1\n", "truncated"),
    (b"P2\n2 1\n100\n1 300\n", "above maxval"),
    (b"P6\n1 1\n255\n\x00\x00\x00", "P6"),
    (b"\x89PNG\r\n\x1a\nnonsense", "not an image"),
    (b"P5\n100000 100000\n255\n\x00", f"more than {MAX_CELLS} cells"),
    (b"P5\n4 1\n255\n\x00\x00\x00\x00", "no free cell"),
])
def test_bad_images_are_located(tmp_path, data, words):
    (tmp_path / "map.pgm").write_bytes(data)
    with pytest.raises(OccupancyError) as e:
        load_occupancy(write_map(tmp_path))
    msg = str(e.value)
    assert words in msg and "map.pgm" in msg or words in msg and "map.yaml" in msg, msg
    if "truncated" in words or "header" in msg:
        assert "byte " in msg


def test_truncated_png(tmp_path):
    from PIL import Image

    Image.fromarray(np.full((40, 40), 255, dtype=np.uint8), "L").save(tmp_path / "t.png")
    data = (tmp_path / "t.png").read_bytes()
    (tmp_path / "t.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(OccupancyError, match="t.png: .*(truncated|corrupt|not an image)"):
        load_occupancy(write_map(tmp_path, image="t.png"))


@pytest.mark.parametrize("size", [(5000, 5000), (100000, 100000)])
def test_huge_png_refused_from_its_header(tmp_path, size):
    import struct
    import zlib

    from PIL import Image

    Image.fromarray(np.full((2, 2), 255, dtype=np.uint8), "L").save(tmp_path / "big.png")
    data = bytearray((tmp_path / "big.png").read_bytes())
    # IHDR: length 4 bytes, "IHDR", width, height, ...; CRC over type and data
    at = data.index(b"IHDR")
    data[at + 4:at + 12] = struct.pack(">II", *size)
    data[at + 17:at + 21] = struct.pack(">I", zlib.crc32(bytes(data[at:at + 17])))
    (tmp_path / "big.png").write_bytes(bytes(data))
    with pytest.raises(OccupancyError, match=f"big.png: .*more than {MAX_CELLS} cells"):
        load_occupancy(write_map(tmp_path, image="big.png"))


def test_an_image_name_that_is_not_a_file_name_is_refused_in_one_short_line(tmp_path):
    for name in ("x" * 20_000, "map\0.pgm"):
        path = tmp_path / "map.yaml"
        path.write_text(yaml.safe_dump({"image": name, "resolution": 0.05, "origin": [0, 0, 0],
                                        "negate": 0, "occupied_thresh": 0.65,
                                        "free_thresh": 0.25}))
        with pytest.raises(OccupancyError, match=r"map.yaml: image: not a file name") as e:
            load_occupancy(path)
        assert len(str(e.value)) < 400
