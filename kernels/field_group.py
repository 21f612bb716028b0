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


def _even_32bit(shape, dtype, components):
    """``shape`` with its last axis padded so a 32-bit field has an even number of elements.

    Taichi 1.7.4 on Vulkan (lavapipe) corrupts trees that mix f64 fields with
    32-bit fields of odd total length (see ``kernels/triangle_contacts.even``);
    the padding entries are never used.
    So at an odd capacity a 32-bit field's ``to_numpy()`` is one entry longer
    along the capacity axis than a 64-bit field's of the same container (in
    f32 precision the real fields too): host code combining fields slices them
    to the entries in use first (``[:n_live]``), never the whole copies.
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    if dtype in (ti.i32, ti.u32, ti.f32) and (int(np.prod(shape)) * components) % 2 == 1:
        shape = shape[:-1] + (shape[-1] + 1,)
    return shape


class FieldGroup:
    """Creates fields in one SNode tree; ``finalize()`` then ``destroy()`` frees it."""

    def __init__(self):
        self._builder = None  # created at the first placed field (an unfinalized builder blocks Taichi)
        self._tree = None
        self.names = []
        self.fields = []

    def scalar(self, owner, name, dtype, shape):
        if shape == ():
            return self._register(owner, name, ti.field(dtype, shape=()))
        return self._place(owner, name, ti.field(dtype), _even_32bit(shape, dtype, 1))

    def vector(self, owner, name, dtype, shape, n=3):
        if shape == ():
            return self._register(owner, name, ti.Vector.field(n, dtype, shape=()))
        return self._place(owner, name, ti.Vector.field(n, dtype), _even_32bit(shape, dtype, n))

    def _place(self, owner, name, field, shape):
        if self._builder is None:
            self._builder = ti.FieldsBuilder()
        self._builder.dense(ti.axes(*range(len(shape))), shape).place(field)
        return self._register(owner, name, field)

    def _register(self, owner, name, field):
        # 0-d fields live in Taichi's default tree (tiny): placed on the root of a
        # FieldsBuilder tree they aliased other fields' memory (Taichi 1.7.4)
        setattr(owner, name, field)
        self.names.append(name)
        self.fields.append(field)
        return field

    def finalize(self):
        if self._builder is not None:
            self._tree = self._builder.finalize()
        self.zero()  # do not rely on fresh SNode trees being zeroed

    def zero(self):
        for f in self.fields:
            f.fill(0)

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
        if src.shape == ():
            dst[None] = src[None]
            continue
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


# ---------------------------------------------------------------------------
# container pool
# ---------------------------------------------------------------------------
# Taichi compiles a kernel once per combination of template arguments, and a
# container passed as ``ti.template()`` is keyed by its identity: a new
# container means recompiling every kernel (seconds).  Simulations therefore
# take their containers from this pool and give them back when they are
# garbage-collected, so a second simulation with the same sizes reuses the
# compiled kernels.
_POOL = {}
_POOL_KEEP = 2  # free containers kept per (class, sizes)
_generation = 0  # counts Taichi resets: a container of an older generation has no fields left


def acquire(cls, *args):
    """A container ``cls(*args)``: a pooled one reset to its initial values, or a new one."""
    free = _POOL.get((cls, args))
    if free:
        obj = free.pop()
        obj.group.zero()
        if hasattr(obj, "initialise"):
            obj.initialise()
        return obj
    obj = cls(*args)
    obj.pool_key = (cls, args)
    obj.pool_generation = _generation
    return obj


_SHARED = {}  # name -> one object per Taichi program (see shared())


def shared(name, make):
    """The one object ``make()`` of this Taichi program under ``name`` (made at the first call).

    For containers every simulation may use as they are (an empty placeholder
    table): sharing keeps the kernels compiled for them.
    """
    if name not in _SHARED:
        _SHARED[name] = make()
    return _SHARED[name]


def clear_pool():
    """Forget every pooled and shared container: called before ``ti.reset()``, which frees their fields."""
    global _generation
    _POOL.clear()
    _SHARED.clear()
    _generation += 1


def release(obj):
    """Give a container back to the pool (or free it if the pool is full)."""
    if obj.pool_generation != _generation:
        return  # its fields went with a Taichi reset
    free = _POOL.setdefault(obj.pool_key, [])
    if len(free) < _POOL_KEEP and obj not in free:
        free.append(obj)
    else:
        obj.group.destroy()
