"""Groups of Taichi fields that can be re-created with a larger capacity.

A buffer that must grow (particles, neighbour list, wall-contact history)
lives in a :class:`FieldGroup`: its fields are placed in one SNode tree
built with ``ti.FieldsBuilder``, so the whole group can be destroyed after
its contents were copied into a bigger group.  By convention the capacity
axis of every field is its *last* index axis (shape ``(..., capacity)``), so
:func:`copy_into` can copy any group into a larger one with numpy.
"""

import contextlib
import math
import warnings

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
        # a new SNode tree starts zeroed (Taichi zero-fills the memory of every tree it creates:
        # tests/engine/test_field_group.py checks it on each backend, memory of destroyed trees
        # reused); a pooled group is zeroed when it is taken again (acquire)
        if self._builder is not None:
            self._tree = self._builder.finalize()

    def zero(self):
        _launch(_fill_fields, tuple(self.fields), 0.0)

    def destroy(self):
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None


# ---------------------------------------------------------------------------
# packed host access
# ---------------------------------------------------------------------------
def _components(field):
    if isinstance(field, ti.MatrixField):
        if field.m != 1:
            raise TypeError("packed access handles scalar and vector fields only")
        return field.n
    return 1


_LAYOUTS = {}


def _layout(fields):
    """Where each field goes in the packed array, cached per tuple of fields: ``(by_shape, length)``,
    ``by_shape`` a tuple of ``(shape, members)`` with ``members`` the ``(field index, offset,
    components)`` of the fields of that index shape (one loop per shape visits them all)."""
    cached = _LAYOUTS.get(fields)
    if cached is None:
        by_shape, offset = {}, 0
        for j, f in enumerate(fields):
            n, shape = _components(f), tuple(f.shape)
            by_shape.setdefault(shape, []).append((j, offset, n))
            offset += math.prod(shape) * n
        cached = _LAYOUTS[fields] = (tuple((shape, tuple(m)) for shape, m in by_shape.items()), offset)
    return cached


# On the CPU, copies of up to this many entries run on the launching thread: waking the thread
# pool costs more than the copy (host reads happen at every output and set-up)
SERIAL_COPY_ENTRIES = 1 << 16


def _serial(shape):
    arch = ti.lang.impl.current_cfg().arch
    return arch.name in ("x64", "arm64") and math.prod(shape) <= SERIAL_COPY_ENTRIES


@ti.func
def _linear_index(I, shape: ti.template()):
    index = 0
    for d in ti.static(range(len(shape))):
        index = index * shape[d] + I[d]
    return index


@ti.kernel
def _transfer(group: ti.template(), packed: ti.types.ndarray(dtype=ti.f64, ndim=1), to_packed: ti.template(),
              rows: ti.i32):
    """Copy every field of ``group`` (a FieldGroup, keyed by identity: no per-field work to find the
    compiled kernel) into ``packed`` (``to_packed``) or back, the entries below ``rows`` along each
    field's capacity axis (its last index axis), at their places in the whole layout.  The accesses
    are written out here, not in a ``ti.func``: Taichi re-parses a function's source at every call
    site it inlines."""
    for g in ti.static(range(len(_layout(group.field_tuple)[0]))):
        shape, members = ti.static(_layout(group.field_tuple)[0][g])
        if ti.static(len(shape) == 0):
            for m in ti.static(members):
                f = ti.static(group.field_tuple[m[0]])
                if ti.static(m[2] == 1):
                    if ti.static(to_packed):
                        packed[m[1]] = ti.cast(f[None], ti.f64)
                    else:
                        f[None] = ti.cast(packed[m[1]], f.dtype)
                else:
                    for c in ti.static(range(m[2])):
                        if ti.static(to_packed):
                            packed[m[1] + c] = ti.cast(f[None][c], ti.f64)
                        else:
                            f[None][c] = ti.cast(packed[m[1] + c], f.dtype)
        else:
            lead, extent = ti.static(shape[:-1], shape[-1])
            ti.loop_config(serialize=ti.static(_serial(shape)))
            for I in ti.grouped(ti.ndrange(*lead, ti.min(rows, extent))):
                entry = _linear_index(I, shape)
                for m in ti.static(members):
                    f = ti.static(group.field_tuple[m[0]])
                    at = m[1] + entry * m[2]
                    if ti.static(m[2] == 1):
                        if ti.static(to_packed):
                            packed[at] = ti.cast(f[I], ti.f64)
                        else:
                            f[I] = ti.cast(packed[at], f.dtype)
                    else:
                        for c in ti.static(range(m[2])):
                            if ti.static(to_packed):
                                packed[at + c] = ti.cast(f[I][c], ti.f64)
                            else:
                                f[I][c] = ti.cast(packed[at + c], f.dtype)


@ti.kernel
def _fill_fields(fields: ti.template(), value: ti.f64):
    for j in ti.static(range(len(fields))):
        f = ti.static(fields[j])
        if ti.static(len(f.shape) == 0):
            f[None] = ti.cast(value, f.dtype)     # a vector field: every component
        else:
            for I in ti.grouped(f):
                f[I] = ti.cast(value, f.dtype)


def _launch(kernel, *args):
    # the kernels unroll one statement per field (a container has up to ~60), and Taichi warns
    # past 32 unrolled iterations: one such kernel per container is what packing is for
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="You are unrolling more than", category=SyntaxWarning)
        kernel(*args)


def _numpy_type(field):
    return ti.lang.util.to_numpy_type(field.dtype)


def array_shape(field):
    """The shape of ``field`` as a numpy array (:func:`read`): its index shape, then its components."""
    n = _components(field)
    return tuple(field.shape) + ((n,) if n > 1 else ())


def array_dtype(field):
    """The numpy dtype of ``field``'s entries."""
    return np.dtype(_numpy_type(field))


def _packed_layout(owner):
    """``(group, {name: (offset, size, shape, dtype)}, length)`` of the whole group of container ``owner``
    (cached on the group: its fields never change; ``group.field_tuple`` is what the kernels read)."""
    group = owner.group
    cached = getattr(group, "_packed", None)
    if cached is None:
        group.field_tuple = fields = tuple(group.fields)
        by_shape, length = _layout(fields)
        where = {}
        for _, members in by_shape:
            for j, offset, _ in members:
                shape = array_shape(fields[j])
                where[group.names[j]] = (offset, math.prod(shape), shape, np.dtype(_numpy_type(fields[j])))
        cached = group._packed = (group, where, length)
    return cached


_read_cache = None   # {id(group): packed array} while a reading() block is open


@contextlib.contextmanager
def reading():
    """A block of reads of one unchanging state (the records of a snapshot): each container is
    copied once, at its first :func:`read`, and later reads in the block use that copy (they
    get arrays of their own).  :func:`write` and :func:`fill` inside the block drop the copies;
    a kernel launched inside must not change fields that were read.  Blocks may nest."""
    global _read_cache
    outer = _read_cache
    if outer is None:
        _read_cache = {}
    try:
        yield
    finally:
        if outer is None:
            _read_cache = None


ALL_ROWS = 2 ** 31 - 1   # ``rows`` of a whole transfer


def _leading(shape, rows):
    """Index of the first ``rows`` entries along the capacity axis (the last index axis) of an array of a
    field of index ``shape`` (components last): ``(:, …, :rows)``; everything for a 0-d field."""
    if rows is None or len(shape) == 0:
        return Ellipsis     # (the array itself; a 0-d one stays an array)
    return (slice(None),) * (len(shape) - 1) + (slice(0, int(rows)),)


def read(owner, *names, rows=None):
    """Fields ``names`` of container ``owner`` as numpy arrays (shapes and dtypes as
    ``Field.to_numpy()`` gives them): a dict name -> array.

    ``rows``: only the first ``rows`` entries along each field's capacity axis (its last index
    axis: the particles in use, ``n_live``), so the copy costs what is in use, not the capacity:
    the arrays are then that much shorter along it.

    One kernel launch copies the container's whole group, whatever is asked for, so that each
    container compiles one such kernel (reading a few fields of a small container costs no more
    than reading them all; at 64 000 particles a snapshot's copy stays a small part of a step's);
    inside a :func:`reading` block, one launch per container for the whole block."""
    if not names:
        return {}
    group, where, length = _packed_layout(owner)
    cached = _read_cache is not None
    packed = _read_cache.get(id(group)) if cached else None
    from_cache = packed is not None
    if packed is None:
        packed = np.empty(length, dtype=np.float64)
        _launch(_transfer, group, packed, True, ALL_ROWS if rows is None else int(rows))
        if cached and rows is None:
            _read_cache[id(group)] = packed
    out = {}
    for name in names:
        offset, size, shape, dtype = where[name]
        field_shape = tuple(getattr(owner, name).shape)
        whole = packed[offset : offset + size].reshape(shape)
        out[name] = whole[_leading(field_shape, rows)].astype(dtype, copy=from_cache or rows is not None)
    return out


def read_one(owner, name, rows=None):
    """One field of ``owner`` as a numpy array (:func:`read`)."""
    return read(owner, name, rows=rows)[name]


def write(owner, values, rows=None):
    """Write whole fields of container ``owner`` from numpy arrays (``values``: name -> array of the
    field's shape, as :func:`read` gives it); the others keep their values.  One kernel launch
    writes the whole group (after one that reads it, unless ``values`` has every field).

    ``rows``: only the first ``rows`` entries along each field's capacity axis, from arrays that
    hold just those (as ``read(..., rows=rows)`` gives them); the entries past them, in every field,
    stay as they are."""
    if not values:
        return
    if _read_cache:
        _read_cache.clear()
    group, where, length = _packed_layout(owner)
    limit = ALL_ROWS if rows is None else int(rows)
    for name, value in values.items():
        expected = where[name][2]
        if rows is not None:
            field_shape = tuple(getattr(owner, name).shape)
            expected = np.empty(expected, dtype=np.bool_)[_leading(field_shape, rows)].shape
        if np.shape(value) != expected:
            raise ValueError(f"field {name!r}: expected shape {expected}, got {np.shape(value)}")
    packed = np.empty(length, dtype=np.float64)
    if len(values) < len(where):
        _launch(_transfer, group, packed, True, limit)
    for name, value in values.items():
        offset, size, shape, _ = where[name]
        field_shape = tuple(getattr(owner, name).shape)
        packed[offset : offset + size].reshape(shape)[_leading(field_shape, rows)] = np.asarray(value)
    _launch(_transfer, group, packed, False, limit)


def fill(owner, value, *names):
    """Set every entry of fields ``names`` of ``owner`` to ``value`` (one kernel launch)."""
    if not names:
        return
    if _read_cache:
        _read_cache.clear()
    _launch(_fill_fields, tuple(getattr(owner, name) for name in names), float(value))


def copy_into(old, new, names, count=None):
    """Copy fields ``names`` of group owner ``old`` into the larger ``new`` (host side, packed).

    Only the first ``count`` entries along the capacity axis are copied
    (all if None); the rest of ``new`` keeps its initial values.
    """
    names = tuple(names)
    sources, targets = read(old, *names), read(new, *names)
    for name in names:
        src = getattr(old, name)
        a, b = sources[name], targets[name]
        if src.shape == ():
            b[...] = a
            continue
        axis = len(src.shape) - 1
        n = src.shape[axis] if count is None else min(count, src.shape[axis])
        index = [slice(None)] * b.ndim
        index[axis] = slice(0, n)
        other = [slice(0, s) for s in src.shape[:-1]]
        index[:axis] = other
        b[tuple(index)] = a[tuple(index)]
    write(new, targets)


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
