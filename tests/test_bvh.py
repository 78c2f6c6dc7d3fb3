import re
import zipfile

import numpy as np
import pytest
from helpers import BVH_ASSETS, TINY, ZIP, header, need_shared, raw_block, split_names

from tweenkit.errors import FormatError
from tweenkit.formats.bvh import bvh_text, clip_to_channels, parse_bvh, read_bvh


def assert_round_trip(text: str, name: str) -> None:
    clip = parse_bvh(text, name)
    out = bvh_text(clip)
    again = parse_bvh(out, name)
    assert np.abs(raw_block(out) - raw_block(text)).max() < 1e-4, name
    src_h, out_h = header(text), header(out)
    assert [h for h in src_h if not h.startswith("OFFSET")] == [h for h in out_h if not h.startswith("OFFSET")], name
    src_off = np.array([[float(v) for v in h.split()[1:]] for h in src_h if h.startswith("OFFSET")])
    out_off = np.array([[float(v) for v in h.split()[1:]] for h in out_h if h.startswith("OFFSET")])
    assert np.abs(src_off - out_off).max() < 1e-4
    ft = lambda t: re.search(r"Frame Time:\s*(\S+)", t).group(1)  # noqa: E731
    assert ft(out) == ft(text)
    assert again.num_frames == clip.num_frames


@pytest.mark.parametrize("path", BVH_ASSETS, ids=lambda p: p.name)
def test_real_asset_round_trip(path):
    assert_round_trip(path.read_text(), path.name)


def test_bandai_namco_round_trip():
    need_shared()
    with zipfile.ZipFile(ZIP) as z:
        for name in split_names("test")[::26]:
            text = z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{name}.bvh").decode()
            assert_round_trip(text, name)


def test_tiny_file_layout_and_values():
    clip = parse_bvh(TINY.replace("\n", "\r\n"), "tiny.bvh")  # CRLF, tabs, exponents
    assert clip.skeleton.names == ["Hips", "Leg"]
    assert clip.fps == pytest.approx(30.0, rel=1e-5)
    assert np.allclose(clip.skeleton.offsets[1], [0, -15, 0])
    assert np.allclose(clip.skeleton.end_sites[1], [0, -10, 0])
    assert np.allclose(clip.positions[:, 0], [[1, 2, 3], [1.5, 2, 3]])
    assert clip.translated.tolist() == [True, False]
    data, channels = clip_to_channels(clip)
    assert channels[1] == ["Xrotation", "Zrotation", "Yrotation"]
    assert np.allclose(data, raw_block(TINY), atol=1e-9)  # 190 stays 190, not -170
    assert "Frame Time: 0.0333333" in bvh_text(clip)


def test_vectorised_reader_matches_line_by_line_on_real_files():
    for path in BVH_ASSETS[:6]:
        text = path.read_text()
        data, _ = clip_to_channels(read_bvh(path))
        assert np.allclose(data, raw_block(text), atol=1e-6)


def test_extra_motion_rows_are_kept():
    # Boxing_Toes declares 3069 frames and holds 3070 rows: every row is read and written back.
    path = next(p for p in BVH_ASSETS if p.name == "Boxing_Toes_assimp.bvh")
    clip = read_bvh(path)
    assert clip.num_frames == len(raw_block(path.read_text())) == 3070
    assert "Frames: 3070" in bvh_text(clip)


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty file"),
        ("   \n\n", "empty file"),
        (TINY.replace("1.5e0 2 3 -10 20 190 5 6 7\n", ""), "truncated MOTION block: header says 2 frames, found 1"),
        (TINY.replace("1.5e0 2 3 -10 20 190 5 6 7", "1.5e0 2 3 -10 20 190 5 6"), "frame 1 has 8 values, expected 9"),
        (TINY.replace("1.5e0 2 3 -10", "1.5e0 2 abc -10"), "frame 1: non-numeric value 'abc'"),
        (TINY.replace("Xrotation Zrotation", "Xrotation Wrotation"), "unknown channel 'Wrotation' on joint 'Leg'"),
        (TINY.replace("MOTION", "MOTON"), "unexpected 'MOTON'"),
        (TINY.replace("Frames: 2", "Frames: two"), "Frames must be an integer"),
        ("HELLO", "not a BVH file"),
    ],
)
def test_malformed_files_name_the_problem(text, message):
    with pytest.raises(FormatError) as e:
        parse_bvh(text, "bad.bvh")
    assert message in str(e.value)
    assert str(e.value).startswith("bad.bvh: ")
    assert "\n" not in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(FormatError, match="no such file"):
        read_bvh(tmp_path / "nope.bvh")


def test_block_formatter_matches_printf():
    from tweenkit.formats.bvh import format_block

    rng = np.random.default_rng(0)
    data = np.concatenate(
        [
            rng.normal(size=(50, 7)) * 10.0 ** rng.integers(-6, 6, size=(50, 7)),
            np.array([[0.0, -0.0, -1e-9, 123456.5, -0.5, 9.9999996, 1e-7]]),
        ]
    )
    expected = "".join(" ".join(f"{v:.6f}" for v in row) + "\n" for row in data).replace("-0.000000", "0.000000")
    assert format_block(data) == expected
