"""Whole batches as Rerun columns: one `send_columns` call per entity per batch.

Rerun's Python SDK encodes a tensor one row at a time (`rr.Tensor` refuses batches), which at
five tensors a sample costs more than assembling the sample does. `tensor_column` builds the
same Arrow array for a whole batch at once, field for field what `rr.Tensor(...).data` gives
per row (tests/test_view_stream.py compares the two), so the viewer cannot tell them apart.

Images: a batch holds channel-first frames, Rerun wants channel-last; `cv2.merge` interleaves
the three planes several times faster than numpy's strided copy (measured 0.06 s vs 0.45 s for
a batch of 64 histories of 25 frames of 112 px), straight into the array Arrow then wraps.
"""

from __future__ import annotations

import cv2
import numpy as np
import pyarrow as pa


def interleave(planes: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """[3, H, W] uint8 -> [H, W, 3], into `out` when given (a contiguous array of that shape)."""
    return cv2.merge([planes[0], planes[1], planes[2]], dst=out)


def strip(frames: np.ndarray, out: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """[N, 3, h, w] uint8 -> one [h, N*w, 3] image `out`, the frames side by side in order;
    `scratch` is a contiguous [N, h, w, 3] array.

    Each frame is interleaved on its own (its planes are contiguous, so `cv2.merge` runs at full
    speed), then the frames' rows are laid side by side in one copy of whole rows. Rejected:
    one merge of the planes transposed to [3, h, N*w] (numpy gathers them in a strided copy
    first, 35% more CPU), and a merge per frame straight into `out`'s columns (OpenCV handles
    the strided target 3x slower)."""
    n, _, h, w = frames.shape
    for j in range(n):
        interleave(frames[j], scratch[j])
    out.reshape(h, n, w * 3)[:] = scratch.reshape(n, h, w * 3).transpose(1, 0, 2)
    return out


class _Arrow:
    """The batch interface `rr.ComponentColumn` reads: a ready Arrow array and its descriptor."""

    def __init__(self, array: pa.Array, descriptor):
        self.array, self.descriptor = array, descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.array

    def component_descriptor(self):
        return self.descriptor


def tensor_column(values: np.ndarray, dim_names: list[str]):
    """A `Tensor:data` column of `values[k]` (as float32) per row k."""
    import rerun as rr
    from rerun._unions import build_dense_union
    from rerun.components import TensorDataBatch

    dt = TensorDataBatch._ARROW_DATATYPE
    n, shape = values.shape[0], values.shape[1:]
    flat = np.array(values, np.float32).reshape(-1)  # a copy: a batch's storage is reused after logging
    per_row = int(np.prod(shape))

    def offsets(step: int) -> pa.Array:
        return pa.array(np.arange(n + 1, dtype=np.int32) * step)

    dims = pa.ListArray.from_arrays(offsets(len(shape)), pa.array(np.tile(np.array(shape, np.uint64), n)),
                                    type=dt.field("shape").type)
    names = pa.ListArray.from_arrays(offsets(len(shape)), pa.array(list(dim_names) * n), type=dt.field("names").type)
    buffer = build_dense_union(dt.field("buffer").type, "F32", pa.ListArray.from_arrays(offsets(per_row), pa.array(flat)))
    array = pa.StructArray.from_arrays([dims, names, buffer], fields=list(dt)).cast(dt)
    descriptor = rr.Tensor.descriptor_data()
    return rr.ComponentColumn(descriptor, _Arrow(array, descriptor))


def image_column(pixels: np.ndarray):
    """An `Image:buffer` column of `pixels[k]` ([H, W, 3] uint8, contiguous) per row, handed to
    Arrow without a copy (`rr.Image.columns` flattens the whole batch once more)."""
    import rerun as rr
    from rerun.components import ImageBufferBatch

    n = pixels.shape[0]
    per_row = pixels[0].size
    array = pa.ListArray.from_arrays(pa.array(np.arange(n + 1, dtype=np.int32) * per_row), pa.array(pixels.reshape(-1)),
                                     type=ImageBufferBatch._ARROW_DATATYPE)
    descriptor = rr.Image.descriptor_buffer()
    return rr.ComponentColumn(descriptor, _Arrow(array, descriptor))
