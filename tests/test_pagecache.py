"""Cold-cache measurement tools on a real file: eviction empties the page cache of it, a read
fills it again, and the bytes read from storage are counted."""

from __future__ import annotations

import os

from lola_data.stream.pagecache import PAGE, evict, files_under, read_bytes, resident_bytes


def test_evicted_file_is_not_resident_and_reading_it_counts_its_bytes(tmp_path):
    path = tmp_path / "sub" / "blob.bin"
    path.parent.mkdir()
    size = 256 * PAGE
    with open(path, "wb") as f:
        f.write(os.urandom(size))
        f.flush()
        os.fsync(f.fileno())  # dirty pages cannot be dropped
    assert files_under(tmp_path) == [path]
    evict([path])
    assert resident_bytes([path]) == (0, size)
    before = read_bytes()
    with open(path, "rb") as f:
        assert len(f.read()) == size
    assert read_bytes() - before >= size
    assert resident_bytes([path]) == (size, size)
