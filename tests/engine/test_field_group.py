"""Packed host access to a container's fields (kernels/field_group.py: read, write, fill) and the
zeroed start of a new container, on the backend under test (cpu, and vulkan in CI's second pass).

Exact round trips: every value goes through one f64 array, and i32, u32, f32 and f64 values are
all exact in f64, so what is written is read back bit for bit, in the field's own dtype."""

import numpy as np
import pytest

pytestmark = pytest.mark.taichi


def _container(ti, capacity):
    from breakdem.kernels.field_group import FieldGroup

    class Container:
        def __init__(self):
            g = self.group = FieldGroup()
            g.scalar(self, "index", ti.i32, capacity)
            g.scalar(self, "seed", ti.u32, ())
            g.vector(self, "position", ti.f64, (2, capacity))
            g.scalar(self, "weight", ti.f32, capacity)
            g.vector(self, "offset", ti.f32, ())
            g.scalar(self, "count", ti.i32, ())
            g.finalize()

    return Container()


def _values(capacity, rng):
    return {"index": rng.integers(-2 ** 31, 2 ** 31 - 1, capacity, dtype=np.int32),
            "seed": np.uint32(4_000_000_001),
            "position": rng.standard_normal((2, capacity, 3)) * 1e-3,
            "weight": rng.standard_normal(capacity).astype(np.float32),
            "offset": np.array([1.5, -2.25, 3e-7], dtype=np.float32),
            "count": np.int32(-17)}


def test_write_then_read_gives_every_value_back_exactly_in_its_own_dtype(ti_arch):
    import taichi as ti

    from breakdem.kernels.field_group import array_shape, read, write

    capacity = 6   # even: no padding entry (kernels/field_group._even_32bit)
    box = _container(ti, capacity)
    values = _values(capacity, np.random.default_rng(3))
    write(box, values)
    back = read(box, *values)
    for name, value in values.items():
        field = getattr(box, name)
        assert back[name].shape == array_shape(field) == np.shape(value), name
        assert back[name].dtype == np.asarray(value).dtype, name
        np.testing.assert_array_equal(back[name], value, err_msg=name)
        np.testing.assert_array_equal(field.to_numpy(), value, err_msg=name)   # Taichi's own copy agrees
    # a subset, in another order, from the same fields
    part = read(box, "weight", "index")
    np.testing.assert_array_equal(part["index"], values["index"])
    np.testing.assert_array_equal(part["weight"], values["weight"])


def test_fill_sets_the_named_fields_only(ti_arch):
    import taichi as ti

    from breakdem.kernels.field_group import fill, read, write

    box = _container(ti, 4)
    values = _values(4, np.random.default_rng(4))
    write(box, values)
    fill(box, 2147483647, "index", "offset")
    back = read(box, *values)
    assert np.all(back["index"] == 2147483647) and np.all(back["offset"] == 2147483647.0)
    for name in ("seed", "position", "weight", "count"):
        np.testing.assert_array_equal(back[name], values[name], err_msg=name)
    box.group.zero()
    assert all(not np.any(a) for a in read(box, *values).values())


def test_a_wrong_shape_is_refused_with_the_field_named(ti_arch):
    import taichi as ti

    from breakdem.kernels.field_group import write

    box = _container(ti, 4)
    with pytest.raises(ValueError, match=r"'position'.*\(2, 4, 3\)"):
        write(box, {"position": np.zeros((4, 3))})


def test_a_container_compiles_one_read_and_one_write_kernel_whatever_is_moved(ti_arch):
    import taichi as ti

    from breakdem.kernels import field_group

    box = _container(ti, 4)
    field_group.read(box, "index", "position")
    field_group.write(box, {"count": 3})
    compiled = field_group._transfer._primal.compiled_kernels
    count = len(compiled)    # a read and a write: two instantiations of the one transfer kernel
    for names in (("index",), ("weight", "seed"), tuple(box.group.names)):
        field_group.read(box, *names)
        field_group.write(box, {name: field_group.read_one(box, name) for name in names})
    assert len(compiled) == count


def test_a_new_container_starts_zeroed_where_a_destroyed_one_held_values(ti_arch):
    """FieldGroup.finalize does not zero a new tree: Taichi zero-fills every tree it creates, also
    where the memory of destroyed trees is reused (checked here over several sizes)."""
    import taichi as ti

    from breakdem.kernels.field_group import fill, read

    nonzero = 0
    for capacity in (8, 64, 520, 4096):
        box = _container(ti, capacity)
        names = box.group.names
        nonzero += sum(int(np.count_nonzero(a)) for a in read(box, *names).values())
        fill(box, 7.0, *names)
        box.group.destroy()
    assert nonzero == 0


def test_rows_read_and_write_the_leading_entries_only(ti_arch):
    """``rows = k``: a read gives the first k entries along each field's capacity axis (the last
    index axis: ``position[:, :k]``, ``index[:k]``) and the 0-d fields whole; a write of such arrays
    changes exactly those entries and leaves every entry past them, in every field, as it was."""
    import taichi as ti

    from breakdem.kernels.field_group import read, write

    capacity, k = 8, 3
    box = _container(ti, capacity)
    rng = np.random.default_rng(5)
    before = _values(capacity, rng)
    write(box, before)
    part = read(box, *before, rows=k)
    np.testing.assert_array_equal(part["index"], before["index"][:k])
    np.testing.assert_array_equal(part["position"], before["position"][:, :k])
    np.testing.assert_array_equal(part["weight"], before["weight"][:k])
    assert part["seed"] == before["seed"] and part["count"] == before["count"]
    new = _values(capacity, rng)
    write(box, {"position": new["position"][:, :k], "index": new["index"][:k]}, rows=k)
    after = read(box, *before)
    np.testing.assert_array_equal(after["position"][:, :k], new["position"][:, :k])
    np.testing.assert_array_equal(after["position"][:, k:], before["position"][:, k:])
    np.testing.assert_array_equal(after["index"], np.r_[new["index"][:k], before["index"][k:]])
    for name in ("weight", "seed", "offset", "count"):     # not written: unchanged, past k and before
        np.testing.assert_array_equal(after[name], before[name], err_msg=name)
    with pytest.raises(ValueError, match="expected shape"):
        write(box, {"index": new["index"]}, rows=k)       # a whole array where k entries are written
