"""The Rerun adapter: arrow arrays built the way Rerun stores them, and time columns.

Rerun converts what an archetype is given (colour lists, tensors, strips) call by call, which
dominates the time spent writing a recording with many small entities. The builders here make
the arrow arrays Rerun stores directly; an archetype takes an arrow array of its component's
type as it is. The component types are read from the installed Rerun through its public
conversion (``BaseBatch.as_arrow_array``), and each builder is checked against that
conversion when the module is imported, so a Rerun whose layout differs falls back to the
generic conversion instead of writing something else.

This is the only module of the package that may depend on how Rerun works inside.
"""

from __future__ import annotations

import functools

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.components import TensorDataBatch


def to_ns(t):
    """Seconds → whole nanoseconds as ``timedelta64[ns]`` (rounded, not truncated)."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def packed_rgba(c):
    """A colour as the packed ``0xRRGGBBAA`` integer rerun stores (alpha 255 when omitted):
    passing it skips rerun's per-call conversion of colour arrays."""
    r, g, b, *a = (int(x) for x in c)
    return (r << 24) | (g << 16) | (b << 8) | (a[0] if a else 255)


@functools.lru_cache(maxsize=4096)
def _packed(*rgba):
    return pa.array(rgba, type=pa.uint32())


def arrow_colours(*cs):
    """Colours as the arrow array rerun stores (``uint32`` 0xRRGGBBAA), cached: an archetype
    takes it as it is, without converting colour arrays on every call."""
    return _packed(*(c if isinstance(c, int) else packed_rgba(c) for c in cs))


def _stored(batch):
    """The arrow array Rerun stores for a component batch: its public conversion."""
    return batch.as_arrow_array()


_TENSOR_TYPE = _stored(TensorDataBatch(np.zeros(1))).type
_TENSOR_BUFFER_TYPE = _TENSOR_TYPE.field("buffer").type
_F64 = [f.name for f in _TENSOR_BUFFER_TYPE].index("F64")
_TENSOR_EMPTY_CHILDREN = [pa.array([], type=f.type) for f in _TENSOR_BUFFER_TYPE]
_TENSOR_NO_NAMES = pa.array([None], type=_TENSOR_TYPE.field("names").type)
_TENSOR_F64_TYPE_ID = pa.array([_TENSOR_BUFFER_TYPE.type_codes[_F64]], type=pa.int8()).buffers()[1]
_TENSOR_OFFSET_0 = pa.array([0], type=pa.int32()).buffers()[1]


def _fast_tensor(values):
    v = np.ascontiguousarray(values, dtype=np.float64).ravel()
    children = list(_TENSOR_EMPTY_CHILDREN)
    children[_F64] = pa.ListArray.from_arrays(
        pa.array([0, len(v)], type=pa.int32()), pa.array(v),
        type=_TENSOR_BUFFER_TYPE.field(_F64).type,
    )
    buffer = pa.Array.from_buffers(
        _TENSOR_BUFFER_TYPE, 1, [None, _TENSOR_F64_TYPE_ID, _TENSOR_OFFSET_0], children=children
    )
    shape = pa.array([[len(v)]], type=_TENSOR_TYPE.field("shape").type)
    return pa.StructArray.from_arrays([shape, _TENSOR_NO_NAMES, buffer], fields=list(_TENSOR_TYPE))


def _slow_tensor(values):
    return _stored(TensorDataBatch(np.ascontiguousarray(values, dtype=np.float64).ravel()))


def tensor_array(values):
    """A 1-D float64 ``TensorData`` arrow array (one tensor), built directly.

    It is exactly what ``rr.components.TensorDataBatch(values)`` gives (checked on import,
    else that conversion is used; the tests compare them too), in ~20 µs instead of ~0.5 ms:
    Rerun's generic conversion goes through a dense-union builder, three casts and an import
    per call, and bar charts (two tensors each) were most of the time spent writing a
    recording.
    """
    return _tensor_builder(values)


_STRIP2D_TYPE = _stored(rr.components.LineStrip2DBatch([[[0.0, 0.0], [1.0, 1.0]]])).type


def _fast_strips2d(strips):
    lens = [len(p) for p in strips]
    flat = pa.array(np.concatenate([np.asarray(p, np.float32).reshape(-1, 2) for p in strips])
                    .ravel() if strips else np.zeros(0, np.float32), type=pa.float32())
    inner = pa.FixedSizeListArray.from_arrays(flat, type=_STRIP2D_TYPE.value_type)
    return pa.ListArray.from_arrays(pa.array(np.r_[0, np.cumsum(lens)].astype(np.int32)), inner,
                                    type=_STRIP2D_TYPE)


def _slow_strips2d(strips):
    return _stored(rr.components.LineStrip2DBatch([np.asarray(p, np.float32) for p in strips]))


def strips2d(strips):
    """2-D line strips as the arrow array Rerun stores (``list<fixed_size_list<f32, 2>>``),
    built at once (checked on import against Rerun's own conversion, else that is used): that
    conversion goes strip by strip, and a chart has dozens (the tests compare the two)."""
    return _strips2d_builder(strips)


def _checked(fast, slow, probe):
    """``fast`` where it builds what ``slow`` (Rerun's conversion) does for ``probe``, else
    ``slow``: a Rerun that stores a component differently gets its own conversion."""
    try:
        if fast(probe).equals(slow(probe)):
            return fast
    except Exception:  # noqa: BLE001 - another layout: the generic conversion is right
        pass
    return slow


_tensor_builder = _checked(_fast_tensor, _slow_tensor, np.array([0.5, -2.0, 3.25]))
_strips2d_builder = _checked(_fast_strips2d, _slow_strips2d,
                             [np.array([[0.0, 1.0], [2.0, 3.5]]), np.array([[4.0, 5.0]] * 3)])


def bar_chart(values, abscissa, widths, colour):
    """``rr.BarChart`` of float values at the given abscissae, its tensors built by
    :func:`tensor_array`."""
    return rr.BarChart(
        tensor_array(values),
        abscissa=tensor_array(abscissa),
        widths=np.asarray(widths, dtype=np.float32),
        color=arrow_colours(colour),
    )
