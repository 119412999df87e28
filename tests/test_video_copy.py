"""Copying a source stream in as a store segment: what is refused, and that what is copied joins
re-encoded segments into one stream that decodes back frame-exact."""

from __future__ import annotations

import av
import numpy as np

from lola_data.store.video import (VideoEncoding, VideoFrameReader, concat_segments, copy_refusal, copy_segment,
                                   encode_segment)

FPS = 30


def _frames(n: int, h: int = 64, w: int = 96, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = np.linspace(0, 255, h * w * 3).reshape(h, w, 3)
    return np.stack([(base + 9 * t + rng.integers(0, 4, (h, w, 3))) % 256 for t in range(n)]).astype(np.uint8)


def _decode(path) -> np.ndarray:
    with av.open(str(path)) as c:
        return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(video=0)])


def test_streams_that_cannot_join_the_store_are_refused_with_the_reason(tmp_path):
    enc = VideoEncoding()
    src = tmp_path / "src.mp4"
    encode_segment(_frames(8), src, FPS, VideoEncoding(g=4, crf=40))
    assert copy_refusal(src, FPS, 8, 64, 96, enc) is None
    assert copy_refusal(src, FPS, 8, 64, 128, enc) == "src.mp4 is 96x64, the feature is 128x64"
    assert copy_refusal(src, FPS, 9, 64, 96, enc) == "src.mp4 has 8 packets for 9 frames"
    h264 = tmp_path / "h264.mp4"
    encode_segment(_frames(8), h264, FPS, VideoEncoding(vcodec="libx264"))
    assert copy_refusal(h264, FPS, 8, 64, 96, enc) == "h264.mp4 is h264 yuv420p, the store's videos are av1 yuv420p"
    (tmp_path / "junk.mp4").write_bytes(b"not a video")
    assert copy_refusal(tmp_path / "junk.mp4", FPS, 8, 64, 96, enc).startswith("junk.mp4 cannot be demuxed")


def test_copied_and_encoded_segments_join_and_decode_frame_exact(tmp_path):
    a, b = _frames(7, seed=1), _frames(5, seed=2)
    encode_segment(a, tmp_path / "a-src.mp4", FPS, VideoEncoding(g=3, crf=45))  # not the store's settings
    copy_segment(tmp_path / "a-src.mp4", tmp_path / "a.mp4", FPS)
    encode_segment(b, tmp_path / "b.mp4", FPS, VideoEncoding())
    concat_segments([tmp_path / "a.mp4", tmp_path / "b.mp4"], [7, 5], tmp_path / "file.mp4", FPS)
    reader = VideoFrameReader()
    got = reader.frames_at(tmp_path / "file.mp4", np.arange(12) / FPS, FPS)
    assert np.array_equal(got[:7], _decode(tmp_path / "a-src.mp4"))  # the source's packets, bit for bit
    assert np.array_equal(got[7:], _decode(tmp_path / "b.mp4"))
    assert np.array_equal(reader.frames_at(tmp_path / "file.mp4", np.array([11, 2, 6]) / FPS, FPS), got[[11, 2, 6]])
    reader.close()
