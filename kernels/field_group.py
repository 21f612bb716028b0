"""Groups of Taichi fields that can be re-created with a larger capacity.

A buffer that must grow (particles, neighbour list, wall-contact history)
lives in a :class:`FieldGroup`: its fields are placed in one SNode tree
built with ``ti.FieldsBuilder``, so the whole group can be destroyed after
its contents were copied into a bigger group.  By convention the capacity
axis of every field is its *last* index axis (shape ``(..., capacity)``), so
:func:`copy_into` can copy any group into a larger one with numpy.
"""

import numpy as np
import taichi as ti


def real_type():
    """The float type Taichi was initialised with (``f64`` or ``f32``)."""
    return ti.lang.impl.get_runtime().default_fp


class FieldGroup:
    """Creates fields in one SNode tree; ``finalize()`` then ``destroy()`` frees it."""

    def __init__(self):
        self._builder = ti.FieldsBuilder()
        self._tree = None
        self.names = []

    def scalar(self, owner, name, dtype, shape):
        return self._place(owner, name, ti.field(dtype), shape)

    def vector(self, owner, name, dtype, shape, n=3):
        return self._place(owner, name, ti.Vector.field(n, dtype), shape)

    def _place(self, owner, name, field, shape):
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        if shape:
            self._builder.dense(ti.axes(*range(len(shape))), shape).place(field)
        else:
            self._builder.place(field)
        setattr(owner, name, field)
        self.names.append(name)
        return field

    def finalize(self):
        self._tree = self._builder.finalize()

    def destroy(self):
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None


def copy_into(old, new, names, count=None):
    """Copy fields ``names`` of group owner ``old`` into the larger ``new`` (numpy, host side).

    Only the first ``count`` entries along the capacity axis are copied
    (all if None); the rest of ``new`` keeps its initial values.
    """
    for name in names:
        src = getattr(old, name)
        dst = getattr(new, name)
        a = src.to_numpy()
        b = dst.to_numpy()
        axis = len(src.shape) - 1
        n = src.shape[axis] if count is None else min(count, src.shape[axis])
        index = [slice(None)] * b.ndim
        index[axis] = slice(0, n)
        other = [slice(0, s) for s in src.shape[:-1]]
        index[:axis] = other
        src_index = list(index)
        b[tuple(index)] = a[tuple(src_index)]
        dst.from_numpy(np.ascontiguousarray(b))
