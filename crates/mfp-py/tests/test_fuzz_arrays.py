"""Property-based fuzzing (hypothesis) of every public entry of `mfp` that takes arrays or
Python structures.

The property, for every call: it either returns results of the documented shapes holding finite
values, or raises ValueError / TypeError / OverflowError (mfp.ModelError is a ValueError) whose
message is one non-empty line naming the argument at fault. Anything else fails the test: a
pyo3 PanicException (it derives from BaseException, so everything is caught), SystemError,
RuntimeError, MemoryError, ... A crash of the interpreter fails the whole run.

Runs are deterministic (`derandomize=True`) and short by default (100 examples per property, a
few seconds); set MFP_FUZZ_EXAMPLES to run more, e.g.
`MFP_FUZZ_EXAMPLES=15000 python -m pytest tests/test_fuzz_arrays.py` (about 12 minutes).
Generated cases that would legitimately allocate more than ~100 MB are not run.

Every bug the fuzzing found has a plain regression test at the end of this file.
"""

import json
import math
import numbers
import os
import struct
import types
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import mfp
from conftest import SMALL, make_futures, make_histories

EXAMPLES = int(os.environ.get("MFP_FUZZ_EXAMPLES", "100"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)

ALLOWED = (ValueError, TypeError, OverflowError)

MODEL = mfp.Model.random(SMALL, seed=3)
H, T, K = MODEL.hist_steps, MODEL.fut_steps, MODEL.modes
# The other variants of the network: rotating point of view, radius / no neighbour policy,
# squared RBF kernel, std sigma convention, no y_mean, one direction, one layer.
TINY = {
    "hist_steps": 3,
    "fut_steps": 4,
    "modes": 2,
    "input_embedding_size": 4,
    "encoder_size": 6,
    "encoder_layers": 1,
    "dyn_embedding_size": 4,
    "nbr_atten_embedding_size": 5,
    "dec_nbr_enc_size": 3,
    "decoder_size": 6,
    "decoder_layers": 1,
    "num_slots": 3,
    "key_dim": 3,
    "key_hidden_size": 4,
    "slot_hidden_size": 4,
}
VARIANTS = [
    MODEL,
    mfp.Model.random(
        dict(TINY, name="rotate-radius", point_of_view="rotate", rbf_kernel="squared",
             sigma="std", bidirectional=False, neighbors={"policy": "radius", "radius": 20.0}),
        seed=5,
    ),
    mfp.Model.random(dict(TINY, name="none", remove_y_mean=False, neighbors={"policy": "none"}), seed=6),
]
CTX_H, CTX_W = 51, 27  # the smallest crop the context network takes
CTX_MODEL = mfp.Model.random(
    dict(TINY, name="ctx", use_context=True, context_height=CTX_H, context_width=CTX_W), seed=7
)
TINY_BYTES = mfp.random_model_bytes(dict(TINY, name="tiny"), seed=8)


# ---- the property ------------------------------------------------------------------------------

def attempt(fn, *args, names=(), **kwargs):
    """(True, result) or (False, exception) for an allowed exception; fail on anything else."""
    try:
        return True, fn(*args, **kwargs)
    except ALLOWED as e:
        check_message(e, names)
        return False, e
    except BaseException as e:  # noqa: BLE001 - PanicException derives from BaseException
        if isinstance(e, KeyboardInterrupt):
            raise
        pytest.fail(
            f"{getattr(fn, '__qualname__', fn)} raised {type(e).__module__}.{type(e).__name__}: {e!r}",
            pytrace=False,
        )


def check_message(e, names):
    msg = str(e)
    assert msg.strip(), f"{type(e).__name__} with an empty message"
    assert "\n" not in msg, f"{type(e).__name__} message is not one line: {msg!r}"
    if names:
        assert any(n in msg for n in names), f"{type(e).__name__} names none of {names}: {msg!r}"


def finite(a):
    return bool(np.isfinite(np.asarray(a, dtype=np.float64)).all())


def check_prediction(p, n, model, fixed=()):
    k, t = model.modes, model.fut_steps
    assert isinstance(p, mfp.Prediction)
    assert (p.n_agents, p.modes, p.fut_steps) == (n, k, t)
    assert p.mode_probs.shape == (n, k) and p.mode_probs.dtype == np.float64
    assert p.means.shape == (n, k, t, 2) and p.means.dtype == np.float64
    assert p.covs.shape == (n, k, t, 2, 2) and p.covs.dtype == np.float64
    assert p.fixed.shape == (n,) and p.fixed.dtype == np.bool_
    assert p.fixed.tolist() == [i in fixed for i in range(n)]
    assert finite(p.mode_probs), p.mode_probs
    assert finite(p.means), "non-finite means"
    assert finite(p.covs), "non-finite covariances"
    assert (p.mode_probs >= 0).all()
    np.testing.assert_allclose(p.mode_probs.sum(axis=1), 1.0, atol=1e-9)


PREDICT_NAMES = ("histories", "neighbors", "rollout", "given", "headings", "threads", "context")
LIK_NAMES = ("histories", "futures", "neighbors", "headings", "given", "context")


# ---- strategies: values, dtypes, layouts -------------------------------------------------------

SPECIALS = [
    math.nan, math.inf, -math.inf, 1e300, -1e300, 1.7976931348623157e308, 3.5e38, -3.5e38,
    6.6e4, 5e-324, 1e-310, -0.0, 2.0**70, 1e15, 1e5, -1e5 - 1.0, 123456.789,
]
REAL_DTYPES = [
    "float64", "float32", "float16", "longdouble", ">f8", ">f4", "<f2", "int8", "int16", "int32",
    "int64", ">i8", "uint8", "uint16", "uint32", "uint64", "bool",
]
ODD_DTYPES = [
    "complex64", "complex128", "object", "U8", "S8", "datetime64[s]", "timedelta64[ms]", "V8",
    [("x", "f8"), ("y", "f8")],
]
ODD_OBJECTS = [
    None, "1.5", b"2", [1.0], (2.0,), 2**70, 2**1100, -(2**70), 1 + 2j, Decimal("1.5"),
    Fraction(1, 3), np.float32(2.5), np.int64(-3), True, object(), {}, float("nan"), 10**400 // 10**300,
]


class Sub(np.ndarray):
    """A trivial ndarray subclass."""


class ArrayLike:
    """Not an ndarray, but convertible through `__array__`."""

    def __init__(self, a):
        self.a = a

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.a, dtype=dtype)


LAYOUTS = [
    "c", "c", "c", "fortran", "strided", "reversed", "swapped", "unaligned", "field", "readonly",
    "broadcast", "list", "tuple", "list_of_arrays", "masked", "subclass", "array_like", "memoryview",
    "scalar_rows",
]


@st.composite
def layout(draw, a):
    """`a` as one of many equivalent Python objects: views with odd strides, lists, subclasses."""
    kind = draw(st.sampled_from(LAYOUTS))
    obj_dtype = a.dtype.kind in "OUSV" or a.dtype.fields is not None
    if kind in ("list", "tuple", "list_of_arrays", "scalar_rows") and max(a.shape, default=0) > 10**6:
        kind = "c"  # a list of 2**40 empty rows is the test's own memory, not mfp's
    if kind == "fortran":
        return np.asfortranarray(a)
    if kind == "strided" and a.ndim and a.size:
        big = np.zeros(tuple(2 * d for d in a.shape), dtype=a.dtype)
        view = big[tuple(slice(None, None, 2) for _ in a.shape)]
        view[...] = a
        return view
    if kind == "reversed" and a.ndim:
        ax = draw(st.integers(0, a.ndim - 1))
        return np.flip(np.flip(a, ax).copy(), ax)
    if kind == "swapped" and a.ndim >= 2:
        i, j = draw(st.permutations(range(a.ndim)))[:2]
        return np.swapaxes(np.swapaxes(a, i, j).copy(), i, j)
    if kind == "unaligned" and not obj_dtype and a.dtype.itemsize > 1:
        buf = np.zeros(a.nbytes + a.dtype.itemsize, dtype=np.uint8)
        u = np.ndarray(a.shape, dtype=a.dtype, buffer=buf, offset=1)
        u[...] = a
        return u
    if kind == "field" and not obj_dtype:
        # A field of a structured array: strides that are not a multiple of the item size.
        pad = draw(st.sampled_from(["u1", "f4", "u2"]))
        rec = np.zeros(a.shape, dtype=[("v", a.dtype), ("pad", pad)])
        rec["v"] = a
        return rec["v"]
    if kind == "readonly":
        b = a.copy()
        b.flags.writeable = False
        return b
    if kind == "broadcast" and a.ndim and a.shape[0] >= 1:
        return np.broadcast_to(a[:1], a.shape)
    if kind == "list":
        return a.tolist()
    if kind == "tuple":
        def tup(x):
            return tuple(tup(v) for v in x) if isinstance(x, list) else x
        return tup(a.tolist())
    if kind == "list_of_arrays" and a.ndim:
        return list(a)
    if kind == "masked":
        return np.ma.masked_array(a, mask=np.zeros(a.shape, bool))
    if kind == "subclass":
        return a.view(Sub)
    if kind == "array_like":
        return ArrayLike(a)
    if kind == "memoryview" and a.dtype.kind in "iufc" and a.dtype.isnative:
        return memoryview(np.ascontiguousarray(a))
    if kind == "scalar_rows" and a.ndim == 1:
        return [x for x in a]  # numpy scalars
    return a


@st.composite
def cast(draw, a, real_only=False):
    """`a` (float64) cast to some dtype, with odd Python objects for object arrays."""
    dtype = draw(st.sampled_from(REAL_DTYPES if real_only else REAL_DTYPES * 2 + ODD_DTYPES))
    with np.errstate(all="ignore"):
        try:
            out = a.astype(dtype)
        except (TypeError, ValueError):
            out = np.zeros(a.shape, dtype=dtype)
    if out.dtype == object and out.size and draw(st.booleans()):
        flat = out.reshape(-1)
        flat[draw(st.integers(0, flat.size - 1))] = draw(st.sampled_from(ODD_OBJECTS))
    return out


def mostly(good, odd, one_in=5):
    """`odd` one time in `one_in`, else `good`."""
    return st.integers(0, one_in - 1).flatmap(lambda i: odd if i == 0 else good)


def rng_of(draw):
    return np.random.default_rng(draw(st.integers(0, 2**32 - 1)))


@st.composite
def trajectories(draw, n, steps):
    """Finite [n, steps, 2] float64 paths at varied scales, spreads and speeds."""
    rng = rng_of(draw)
    origin = draw(st.sampled_from([0.0, 1.0, -40.0, 1e3, 1e6, 1e12, 1e300]))
    spread = draw(st.sampled_from([0.0, 1e-300, 1e-6, 1.0, 30.0, 1e4, 1e5, 1e6]))
    speed = draw(st.sampled_from([0.0, 1e-9, 0.1, 3.0, 30.0, 1e3, 3e4]))
    noise = draw(st.sampled_from([0.0, 1e-12, 0.05, 1.0]))
    kind = draw(st.sampled_from(["drive", "drive", "noise", "same", "stacked"]))
    t = np.arange(steps, dtype=np.float64)
    heading = rng.uniform(-np.pi, np.pi, size=(n, 1))
    start = origin + spread * rng.normal(size=(n, 1, 2))
    if kind == "same":
        start = np.broadcast_to(start[:1], start.shape)
    v = speed * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    out = start + v * t[None, :, None]
    if kind == "noise":
        out = out + rng.normal(size=out.shape) * max(spread, 1.0)
    elif kind == "stacked":
        out = out - out[:, -1:, :] + origin
    out = out + noise * rng.normal(size=out.shape)
    return np.ascontiguousarray(out, dtype=np.float64)


@st.composite
def poke(draw, a, one_in=4):
    """Sometimes a copy of `a` with a few special values (NaN, inf, huge, subnormal, ...)."""
    if a.size == 0 or draw(st.integers(0, one_in - 1)) != 0:
        return a
    a = a.copy()
    flat = a.reshape(-1)
    for _ in range(draw(st.integers(1, 3))):
        flat[draw(st.integers(0, flat.size - 1))] = draw(st.sampled_from(SPECIALS))
    return a


def odd_shape(draw, good):
    """A shape near `good`: wrong rank, zero-length or huge axes, one axis off."""
    kind = draw(st.sampled_from(["good", "good", "off_by_one", "rank", "zero", "huge_empty", "any"]))
    shape = list(good)
    if kind == "off_by_one" and shape:
        i = draw(st.integers(0, len(shape) - 1))
        shape[i] = max(0, shape[i] + draw(st.sampled_from([-1, 1, 2])))
    elif kind == "rank":
        if shape and draw(st.booleans()):
            shape.pop(draw(st.integers(0, len(shape) - 1)))
        else:
            shape.insert(draw(st.integers(0, len(shape))), draw(st.sampled_from([1, 2])))
    elif kind == "zero" and shape:
        shape[draw(st.integers(0, len(shape) - 1))] = 0
    elif kind == "huge_empty":
        shape = shape or [1]
        shape[draw(st.integers(0, len(shape) - 1))] = 0
        shape.insert(draw(st.integers(0, len(shape))), draw(st.sampled_from([2**31, 2**40, 10**12])))
    elif kind == "any":
        shape = draw(st.lists(st.sampled_from([0, 1, 2, 3, 5, 6, 8, 9]), max_size=5))
    return tuple(shape)


@st.composite
def array_input(draw, good_shape, real_only=False, values=None, odd=True):
    """An array-like meant for an argument of shape `good_shape`: any dtype, shape, layout;
    `odd=False`: the right shape and a real dtype, in any layout, rarely a special value."""
    shape = odd_shape(draw, good_shape) if odd else tuple(good_shape)
    size = math.prod(shape)
    assume(size <= 200_000)
    if values is not None and shape == tuple(good_shape):
        a = values
    elif len(shape) == 3 and size:
        a = draw(trajectories(shape[0], shape[1]))[..., :1].repeat(shape[2], axis=2) if shape[2] != 2 \
            else draw(trajectories(shape[0], shape[1]))
    else:
        try:
            a = rng_of(draw).normal(size=shape) * draw(st.sampled_from([1.0, 100.0, 1e6]))
        except (ValueError, MemoryError):
            a = np.zeros((0,))
    a = draw(poke(np.asarray(a, dtype=np.float64), one_in=4 if odd else 12))
    if not odd:
        dtype = draw(st.sampled_from(["float64", "float64", "float32", ">f8", "float16", "int32"]))
        with np.errstate(all="ignore"):
            return draw(layout(a.astype(dtype)))
    return draw(layout(draw(cast(a, real_only=real_only))))


def some_array(good_shape, values=None):
    """Mostly well-formed, sometimes odd array-likes for `good_shape`."""
    return mostly(array_input(good_shape, values=values, odd=False), array_input(good_shape, values=values))


def n_rows(obj):
    return len(np.asarray(obj.a if isinstance(obj, ArrayLike) else obj))


def non_real(obj):
    """Whether `obj` holds complex numbers, strings, dates or records (which must be refused)."""
    try:
        a = np.asarray(obj.a if isinstance(obj, ArrayLike) else obj)
    except Exception:  # noqa: BLE001
        return False
    if a.dtype.kind in "cUSMmV":
        return True
    return a.dtype.kind == "O" and any(
        isinstance(x, (str, bytes)) or (isinstance(x, numbers.Complex) and not isinstance(x, numbers.Real))
        for x in a.ravel()
    )


def as_reference(obj):
    """The plain C-order float64 copy `obj` stands for, or None when it is not a real array."""
    try:
        a = np.asarray(obj)
        if a.dtype.kind not in "biuf" or a.dtype.fields is not None:
            return None
        with np.errstate(all="ignore"):
            return np.array(a, dtype=np.float64, order="C")
    except Exception:  # noqa: BLE001
        return None


INDEX_KEYS = st.one_of(
    st.integers(-3, 12),
    st.sampled_from([2**70, -(2**70), 2**63, 2**64 - 1, True, False, 1.0, 1.5, "1", None, b"\x01",
                     np.int64(1), np.uint64(2), np.int8(-1), np.float64(0.0), (0,)]),
)
INDEXES = st.one_of(INDEX_KEYS, st.sampled_from([[0], np.array(1), np.array([1])]))


@st.composite
def neighbors_input(draw, n, reusable=False, valid=False):
    """None, valid lists, and lists with negative / out-of-range / self / duplicate indices;
    `reusable`: no generators; `valid`: only valid ones."""
    kinds = ["none", "valid", "valid", "array"] if valid else ["none", "valid", "valid", "valid", "mutated", "junk", "array"]
    kind = draw(st.sampled_from(kinds))
    if kind == "none":
        return None
    lists = []
    for a in range(n):
        others = [m for m in range(n) if m != a]
        lists.append(draw(st.lists(st.sampled_from(others), unique=True)) if others else [])
    if kind == "valid":
        container = draw(st.sampled_from([list, tuple] if reusable else [list, tuple, "gen"]))
        inner = draw(st.sampled_from(["list", "tuple", "array", "set", "numpy_ints"]))

        def build(lst):
            if inner == "set":
                return set(lst)
            if inner == "array":
                return np.array(lst, dtype=draw(st.sampled_from(["int64", "uint8", "int32"])))
            if inner == "numpy_ints":
                return [np.int64(m) for m in lst]
            return tuple(lst) if inner == "tuple" else list(lst)

        rows = [build(lst) for lst in lists]
        return (x for x in rows) if container == "gen" else container(rows)
    if kind == "mutated":
        op = draw(st.sampled_from(["index", "append", "drop_list", "add_list", "self", "dup", "inner"]))
        if op == "index" and any(lists):
            a = draw(st.sampled_from([i for i, lst in enumerate(lists) if lst]))
            lists[a][draw(st.integers(0, len(lists[a]) - 1))] = draw(INDEXES)
        elif op == "append":
            lists[draw(st.integers(0, n - 1))].append(draw(INDEXES))
        elif op == "drop_list":
            lists.pop()
        elif op == "add_list":
            lists.append([])
        elif op == "self":
            a = draw(st.integers(0, n - 1))
            lists[a].append(a)
        elif op == "dup" and any(lists):
            a = draw(st.sampled_from([i for i, lst in enumerate(lists) if lst]))
            lists[a].append(lists[a][0])
        elif op == "inner":
            lists[draw(st.integers(0, n - 1))] = draw(st.sampled_from([None, 3, "01", b"\x00", {0: 1}, 1.5]))
        return lists
    if kind == "array":
        return np.array([[(a + 1) % n] for a in range(n)]) if n > 1 else np.zeros((1, 0), np.int64)
    return draw(st.sampled_from([5, "0123", b"\x00", {0: [1]}, 1.5, [[[]]], object(), np.zeros(0), [None] * n]))


GOOD_ROLLOUTS = st.sampled_from([None, "interactive", "independent", np.str_("independent")])
ROLLOUTS = mostly(
    GOOD_ROLLOUTS, st.sampled_from(["Interactive", "", "teacher", 3, b"interactive", ["interactive"], None])
)
GOOD_THREADS = st.sampled_from([None, 0, 1, np.int64(1), True])
THREADS = mostly(
    GOOD_THREADS, st.sampled_from([2, 7, -1, 2**70, -(2**70), 2**64, 1.0, "1", [1], np.uint64(2**64 - 1)])
)


@st.composite
def headings_input(draw, n, valid=False):
    kind = draw(st.sampled_from(["none", "good"] if valid else ["none", "none", "good", "good", "array"]))
    if kind == "none":
        return None
    values = rng_of(draw).uniform(-10, 10, size=n) * draw(st.sampled_from([1.0, 1e10, 1e300]))
    if kind == "good":
        return draw(array_input((n,), values=values, odd=False))
    return draw(array_input((n,), values=values))


@st.composite
def plans(draw, hist, steps, valid=False):
    """A {agent: plan} dict: valid plans near the agents, and broken keys and values."""
    n = hist.shape[0]
    kinds = ["none", "empty", "valid", "valid"] if valid else ["none", "empty", "valid", "valid", "valid", "odd", "junk"]
    kind = draw(st.sampled_from(kinds))
    if kind == "none":
        return None
    if kind == "empty":
        return {}
    agents = draw(st.lists(st.integers(0, n - 1), unique=True, min_size=1, max_size=n))
    futs = plan_values(draw, hist, steps, near=valid)
    out = {a: futs[a] for a in agents}
    if kind == "valid":
        key = draw(st.sampled_from([int, np.int64, np.uint8]))
        return {key(a): draw(array_input((steps, 2), values=v, odd=False)) for a, v in out.items()}
    if kind == "odd":
        op = draw(st.sampled_from(["key", "value", "both"]))
        if op in ("key", "both"):
            out[draw(INDEX_KEYS)] = futs[0]
        if op in ("value", "both"):
            a = draw(st.sampled_from(agents))
            out[a] = draw(some_array((steps, 2), values=futs[a]))
        return out
    return draw(st.sampled_from([[futs[0]], (0, futs[0]), "plan", 5, [(0, futs[0])], set()]))


def plan_values(draw, hist, steps, near=False):
    """[n, steps, 2] futures continuing `hist` (constant velocity, noise, or far away)."""
    rng = rng_of(draw)
    wild = not near and draw(st.integers(0, 3)) == 0
    s = np.arange(1, steps + 1, dtype=np.float64)
    with np.errstate(all="ignore"):
        v = hist[:, -1] - hist[:, -2] if hist.shape[1] >= 2 else np.zeros_like(hist[:, -1])
        fut = hist[:, -1][:, None, :] + s[None, :, None] * v[:, None, :]
        noise = [0.0, 0.1, 10.0, 1e3, 1e4, 1e6, 1e30] if wild else [0.0, 1e-9, 0.1, 1.0, 10.0, 300.0]
        fut = fut + rng.normal(size=fut.shape) * draw(st.sampled_from(noise))
        if wild:
            fut = fut + draw(st.sampled_from([0.0, 1e5, -1e7, 1e300]))
    return np.nan_to_num(fut, nan=0.0, posinf=1e308, neginf=-1e308)


def scene_strategy(model, max_n=6):
    return st.integers(1, max_n).flatmap(lambda n: trajectories(n, model.hist_steps))


# ---- histories ---------------------------------------------------------------------------------

@FUZZ
@given(data=st.data())
def test_fuzz_histories(data):
    """Any array-like as histories; layouts of the same values give the same answer."""
    model = data.draw(st.sampled_from(VARIANTS))
    n = data.draw(st.integers(1, 6))
    good = (n, model.hist_steps, 2)
    obj = data.draw(mostly(array_input(good, odd=False), array_input(good), one_in=2))
    rollout = data.draw(st.sampled_from(["interactive", "independent"]))
    ok, out = attempt(model.predict, obj, rollout=rollout, names=("histories",))
    if ok:
        assert not non_real(obj), "non-real histories were accepted"
        check_prediction(out, n_rows(obj), model)
    ref = as_reference(obj)
    if ref is not None:
        ok2, out2 = attempt(model.predict, ref, rollout=rollout, names=("histories",))
        assert ok == ok2, (out, out2)
        if ok:
            np.testing.assert_array_equal(out.means, out2.means)
            np.testing.assert_array_equal(out.covs, out2.covs)
        else:
            assert str(out) == str(out2)


@FUZZ
@given(data=st.data())
def test_fuzz_predict_arguments(data):
    """Histories with neighbours, plans, headings, rollout and threads of every kind."""
    model = data.draw(st.sampled_from(VARIANTS))
    hist = data.draw(scene_strategy(model, max_n=data.draw(st.sampled_from([3, 6, 40]))))
    odd = data.draw(st.sampled_from([None, None, "histories", "neighbors", "given", "headings", "rollout", "threads"]))
    if odd == "histories":
        hist = data.draw(poke(hist, one_in=2))
    n = hist.shape[0]
    nbrs = data.draw(neighbors_input(n, valid=odd != "neighbors"))
    plan = data.draw(plans(hist, model.fut_steps, valid=odd != "given"))
    heads = data.draw(headings_input(n, valid=odd != "headings"))
    rollout = data.draw(ROLLOUTS if odd == "rollout" else GOOD_ROLLOUTS)
    threads = data.draw(THREADS if odd == "threads" else GOOD_THREADS)
    kwargs = {k: v for k, v in dict(neighbors=nbrs, given=plan, headings=heads, rollout=rollout,
                                    threads=threads).items() if v is not None or data.draw(st.booleans())}
    hist_obj = data.draw(layout(hist) if odd != "histories" else some_array(hist.shape, values=hist))
    ok, out = attempt(model.predict, hist_obj, names=PREDICT_NAMES, **kwargs)
    if ok:
        fixed = set(int(k) for k in plan) if isinstance(plan, dict) else set()
        check_prediction(out, n_rows(hist_obj), model, fixed)
        assert out.rollout in ("interactive", "independent")
        if not isinstance(nbrs, types.GeneratorType):
            # The calling thread alone computes the same numbers as the pool.
            other = dict(kwargs, threads=0 if kwargs.get("threads") else 1)
            again = model.predict(hist_obj, **other)
            np.testing.assert_array_equal(again.means, out.means)
            np.testing.assert_array_equal(again.covs, out.covs)


LARGE_EXAMPLES = max(5, EXAMPLES // 40)


@settings(FUZZ, max_examples=LARGE_EXAMPLES)
@given(data=st.data())
def test_fuzz_large_scenes(data):
    """Thousands of agents: refused over the edge limit before any work, else predicted."""
    model = data.draw(st.sampled_from(VARIANTS))
    policy = model.config["neighbors"]["policy"]
    n = data.draw(st.sampled_from([300, 2048, 2049, 2100, 5000, 20000]))
    nbrs = data.draw(st.sampled_from(["none", "ring", "empty"]))
    # Legitimate scenes of more than ~2 million attention edges are not run (~100 MB).
    if nbrs == "none" and policy != "none" and n * (n - 1) <= 1 << 22 and n > 1000:
        return
    hist = make_histories(n, model.hist_steps, seed=n) * data.draw(st.sampled_from([1.0, 1e-3, 50.0]))
    lists = {"none": None, "ring": [[(a + 1) % n] for a in range(n)], "empty": [[] for _ in range(n)]}[nbrs]
    fn = data.draw(st.sampled_from(["predict", "many", "log_likelihood", "rasterize"]))
    if fn == "predict":
        ok, out = attempt(model.predict, hist, neighbors=lists, rollout="independent", names=("histories",))
        if ok:
            check_prediction(out, n, model)
    elif fn == "many":
        ok, out = attempt(model.predict_many, [{"histories": hist, "neighbors": lists}], names=("histories",))
        if ok:
            check_prediction(out[0], n, model)
    elif fn == "log_likelihood":
        fut = make_futures(hist, model.fut_steps)
        ok, out = attempt(model.log_likelihood, hist, fut, neighbors=lists, names=("histories",))
        if ok:
            assert out.shape == (n,) and finite(out)
    elif n <= 5000:
        ok, out = attempt(mfp.rasterize, hist, neighbors=lists, height=60, width=30, names=("neighbors",))
        if ok:
            assert out.shape == (n, 3, 60, 30)
    else:
        return
    if policy == "all" and nbrs == "none" and n * (n - 1) > 1 << 22:
        assert not ok and "the limit of" in str(out), out


# ---- likelihoods -------------------------------------------------------------------------------

@FUZZ
@given(data=st.data())
def test_fuzz_likelihoods(data):
    """log_likelihood, marginal_log_density, mode_posterior, conditional_log_likelihood."""
    model = data.draw(st.sampled_from(VARIANTS))
    hist = data.draw(scene_strategy(model))
    n, t, k = hist.shape[0], model.fut_steps, model.modes
    odd = data.draw(st.sampled_from([None, None, "histories", "futures", "neighbors", "headings", "given"]))
    fut_values = plan_values(data.draw, hist, t, near=odd != "futures")
    fut = data.draw(array_input((n, t, 2), values=fut_values, odd=odd == "futures"))
    nbrs = data.draw(neighbors_input(n, reusable=True, valid=odd != "neighbors"))
    heads = data.draw(headings_input(n, valid=odd != "headings"))
    hist_obj = data.draw(layout(hist) if odd != "histories" else some_array(hist.shape, values=hist))
    for fn, shape in (
        (model.log_likelihood, (n,)),
        (model.marginal_log_density, (n, t)),
        (model.mode_posterior, (n, k)),
    ):
        ok, out = attempt(fn, hist_obj, fut, neighbors=nbrs, headings=heads, names=LIK_NAMES)
        if ok:
            assert isinstance(out, np.ndarray) and out.shape == shape and out.dtype == np.float64
            assert finite(out), (fn.__name__, out)
            if fn == model.mode_posterior:
                np.testing.assert_allclose(out.sum(axis=1), 1.0, atol=1e-9)
    plan = data.draw(plans(hist, t, valid=odd != "given"))
    ok, out = attempt(model.conditional_log_likelihood, hist_obj, fut, plan, neighbors=nbrs,
                      headings=heads, names=LIK_NAMES)
    if ok:
        assert out.shape == (n,) and out.dtype == np.float64
        fixed = set(int(a) for a in plan) if isinstance(plan, dict) else set()
        for a in range(n):
            assert math.isnan(out[a]) if a in fixed else math.isfinite(out[a]), (a, fixed, out)


# ---- predict_many ------------------------------------------------------------------------------

SCENE_KEYS = ["histories", "neighbors", "headings", "given", "context"]


@st.composite
def scene_input(draw, model):
    hist = draw(scene_strategy(model, max_n=4))
    n = hist.shape[0]
    kind = draw(st.sampled_from(["array", "array", "dict", "dict", "dict", "odd_dict", "junk"]))
    if kind == "array":
        return draw(layout(draw(poke(hist))))
    if kind == "junk":
        return draw(st.sampled_from([None, 5, "abc", [], [[]], {}, np.zeros(0), object()]))
    scene = {"histories": draw(layout(hist))}
    valid = kind == "dict"
    for key, value in (("neighbors", neighbors_input(n, reusable=True, valid=valid)),
                       ("headings", headings_input(n, valid=valid)),
                       ("given", plans(hist, model.fut_steps, valid=valid))):
        if draw(st.booleans()):
            scene[key] = draw(value)
    if kind == "odd_dict":
        op = draw(st.sampled_from(["drop", "bogus", "int_key", "none_hist", "context"]))
        if op == "drop":
            del scene["histories"]
        elif op == "bogus":
            scene[draw(st.sampled_from(["history", "Histories", "", "given "]))] = hist
        elif op == "int_key":
            scene[draw(st.sampled_from([0, None, b"histories", ("histories",)]))] = hist
        elif op == "none_hist":
            scene["histories"] = None
        else:
            scene["context"] = np.zeros((n, 3, CTX_H, CTX_W), np.uint8)
    return scene


@FUZZ
@given(data=st.data())
def test_fuzz_predict_many(data):
    model = data.draw(st.sampled_from(VARIANTS))
    scenes = data.draw(st.lists(scene_input(model), max_size=4))
    container = data.draw(st.sampled_from(["list", "list", "tuple", "gen", "junk"]))
    rollout = data.draw(mostly(GOOD_ROLLOUTS, ROLLOUTS))
    arg = {"list": scenes, "tuple": tuple(scenes), "gen": (s for s in scenes)}.get(
        container, data.draw(st.sampled_from([None, 5, "abc", {"histories": None}, b"\x00"])))
    ok, out = attempt(model.predict_many, arg, rollout=rollout, names=("scenes", "rollout"))
    if ok:
        assert isinstance(out, list) and len(out) == len(scenes)
        for s, p in zip(scenes, out):
            n = n_rows(s["histories"] if isinstance(s, dict) else s)
            plan = s.get("given") if isinstance(s, dict) else None
            check_prediction(p, n, model, set(int(a) for a in plan) if isinstance(plan, dict) else set())
            # The same scene alone gives the same prediction.
            kw = dict(s) if isinstance(s, dict) else {"histories": s}
            kw = {k: v for k, v in kw.items() if v is not None}
            alone = model.predict(**kw, rollout=rollout)
            np.testing.assert_array_equal(alone.means, p.means)


# ---- context -----------------------------------------------------------------------------------

@FUZZ
@given(data=st.data())
def test_fuzz_context(data):
    n = data.draw(st.integers(1, 3))
    hist = data.draw(trajectories(n, CTX_MODEL.hist_steps))
    rng = rng_of(data.draw)
    values = rng.integers(0, 256, size=(n, 3, CTX_H, CTX_W)).astype(np.float64)
    ctx = data.draw(some_array((n, 3, CTX_H, CTX_W), values=values))
    fn = data.draw(st.sampled_from(["predict", "log_likelihood", "many"]))
    if fn == "predict":
        ok, out = attempt(CTX_MODEL.predict, hist, context=ctx, names=("context", "histories", "futures"))
    elif fn == "many":
        ok, out = attempt(CTX_MODEL.predict_many, [{"histories": hist, "context": ctx}], names=("context", "histories", "futures"))
        out = out[0] if ok else out
    else:
        fut = make_futures(hist, CTX_MODEL.fut_steps)
        ok, out = attempt(CTX_MODEL.log_likelihood, hist, fut, context=ctx, names=("context", "histories", "futures"))
    if ok and fn == "log_likelihood":
        assert out.shape == (n,) and finite(out)
    elif ok:
        check_prediction(out, n, CTX_MODEL)
    a = np.asarray(ctx) if not isinstance(ctx, (list, tuple)) else None
    if fn == "predict" and a is not None and a.dtype.kind in "biuf" and a.dtype.fields is None:
        # Same values, plain layout: same answer.
        plain = a.dtype if a.dtype in (np.dtype(np.uint8), np.dtype(np.float32)) else np.float64
        ref = np.array(a, dtype=plain, order="C")
        ok2, out2 = attempt(CTX_MODEL.predict, hist, context=ref, names=("context", "histories", "futures"))
        assert ok == ok2, (out, out2)
        if ok:
            np.testing.assert_array_equal(out.means, out2.means)


# ---- Prediction.sample -------------------------------------------------------------------------

INTS = st.one_of(
    st.integers(-5, 50),
    st.sampled_from([2**62, 2**63 - 1, 2**63, 2**64 - 1, 2**64, 2**70, -(2**70), 10**12, 1 << 27]),
)
ODD_NUMBERS = st.sampled_from([None, 1.0, 2.5, math.nan, "3", b"3", True, False, np.int64(3), np.uint64(7),
                               np.int8(-1), np.float64(2.0), [3], 1 + 0j, Decimal(3), Fraction(6, 2)])
SAMPLE_PRED = MODEL.predict(make_histories(3, H))
SAMPLE_GIVEN = MODEL.predict(make_histories(3, H), given={1: make_futures(make_histories(3, H), T)[1]})


@FUZZ
@given(num=st.one_of(INTS, ODD_NUMBERS), seed=st.one_of(INTS, ODD_NUMBERS), which=st.booleans())
def test_fuzz_sample(num, seed, which):
    p = SAMPLE_GIVEN if which else SAMPLE_PRED
    n, t = p.n_agents, p.fut_steps
    if isinstance(num, (int, np.integer)) and not isinstance(num, bool) and 0 <= int(num):
        points = int(num) * n * t
        # Legitimate requests of more than ~64 MB are not run; over the limit must be refused.
        if 4_000_000 < points <= 1 << 27:
            return
    ok, out = attempt(p.sample, num, seed=seed, names=("num", "seed"))
    if ok:
        assert out.shape == (int(num), n, t, 2) and out.dtype == np.float64 and finite(out)
        if p is SAMPLE_GIVEN and out.size:
            np.testing.assert_array_equal(out[:, 1], np.broadcast_to(p.means[1, 0], out[:, 1].shape))
        if seed is not None:
            np.testing.assert_array_equal(out, p.sample(num, seed=seed))


# ---- models ------------------------------------------------------------------------------------

def header_of(data):
    (length,) = struct.unpack("<Q", data[:8])
    return json.loads(data[8 : 8 + length]), data[8 + length :]


def with_header(header, body):
    text = json.dumps(header).encode()
    return struct.pack("<Q", len(text)) + text + body


@st.composite
def mutated_model_bytes(draw):
    data = bytearray(TINY_BYTES)
    header, body = header_of(bytes(data))
    kind = draw(st.sampled_from(["flip", "weights", "weights", "truncate", "extend", "length", "tensor",
                                 "config", "config"]))
    if kind == "flip":
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(data) - 1))
            data[i] = draw(st.integers(0, 255))
        return bytes(data)
    if kind == "weights":
        # Bit flips and whole values in the weights (finite, possibly huge, or not finite).
        body = bytearray(body)
        for _ in range(draw(st.integers(1, 6))):
            i = draw(st.integers(0, len(body) // 4 - 1)) * 4
            if draw(st.booleans()):
                body[i + draw(st.integers(0, 3))] ^= 1 << draw(st.integers(0, 7))
            else:
                v = draw(st.sampled_from([3.4e38, -3.4e38, 1e30, 1e10, 1e-45, 0.0, math.inf, math.nan, 88.0, -88.0]))
                body[i : i + 4] = struct.pack("<f", v)
        return with_header(header, bytes(body))
    if kind == "truncate":
        return bytes(data[: draw(st.integers(0, len(data) - 1))])
    if kind == "extend":
        return bytes(data) + draw(st.binary(min_size=1, max_size=64))
    if kind == "length":
        return struct.pack("<Q", draw(st.sampled_from([0, 1, 7, 2**32, 2**63, 2**64 - 1, len(data)]))) + bytes(data[8:])
    if kind == "tensor":
        name = draw(st.sampled_from(sorted(k for k in header if k != "__metadata__")))
        entry = header[name]
        field = draw(st.sampled_from(["dtype", "shape", "data_offsets", "drop", "rename"]))
        if field == "dtype":
            entry["dtype"] = draw(st.sampled_from(["F64", "F16", "BF16", "I32", "U8", "BOOL", "F8_E4M3", "x"]))
        elif field == "shape":
            entry["shape"] = draw(st.lists(st.sampled_from([0, 1, 2, 3, 4, 2**32, 2**62]), max_size=4))
        elif field == "data_offsets":
            a, b = entry["data_offsets"]
            entry["data_offsets"] = [draw(st.sampled_from([a, b, 0, a + 1, 2**63])), draw(st.sampled_from([a, b, b + 4, 2**64 - 1]))]
        elif field == "drop":
            del header[name]
        else:
            header[name + "x"] = header.pop(name)
        return with_header(header, body)
    # The config JSON in the metadata.
    config = json.loads(header["__metadata__"]["mfp.config"])
    key = draw(st.sampled_from(sorted(config) + ["bogus"]))
    config[key] = draw(config_value(key))
    header["__metadata__"]["mfp.config"] = json.dumps(config)
    if draw(st.integers(0, 3)) == 0:
        # Bit flips in the weights (finite, possibly huge values).
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(body) - 1))
            body = body[:i] + bytes([draw(st.integers(0, 255))]) + body[i + 1 :]
    return with_header(header, body)


def check_model(model, data):
    """A model that loaded must predict finite values on a plain scene (or refuse it)."""
    assert isinstance(model, mfp.Model)
    n = data.draw(st.integers(1, 4))
    hist = make_histories(n, model.hist_steps) if model.hist_steps >= 2 else np.zeros((n, 1, 2))
    if model.config.get("use_context"):
        return
    for rollout in ("interactive", "independent"):
        ok, p = attempt(model.predict, hist, rollout=rollout, names=PREDICT_NAMES + ("model",))
        if ok:
            check_prediction(p, n, model)
    fut = make_futures(hist, model.fut_steps) if model.hist_steps >= 2 else np.zeros((n, model.fut_steps, 2))
    ok, ll = attempt(model.log_likelihood, hist, fut, names=LIK_NAMES + ("model",))
    if ok:
        assert finite(ll), ll


@FUZZ
@given(data=st.data())
def test_fuzz_from_bytes(data):
    kind = data.draw(st.sampled_from(["random", "mutated", "mutated", "mutated", "type"]))
    if kind == "random":
        blob = data.draw(st.binary(max_size=600))
    elif kind == "mutated":
        blob = data.draw(mutated_model_bytes())
    else:
        blob = data.draw(st.sampled_from([None, 5, "abc", [1, 2], np.zeros(8, np.uint8), b"", 2**70]))
    wrap = data.draw(st.sampled_from([bytes, bytearray, memoryview]))
    arg = wrap(blob) if isinstance(blob, bytes) else blob
    ok, out = attempt(mfp.Model.from_bytes, arg, names=("data", "model"))
    if ok:
        check_model(out, data)
    elif isinstance(blob, bytes):
        assert isinstance(out, mfp.ModelError), repr(out)


REFERENCE_CONFIG = mfp.Model.random(None).config
CONFIG_KEYS = [
    "format_version", "name", "hist_steps", "fut_steps", "dt", "modes", "input_embedding_size",
    "encoder_size", "encoder_layers", "dyn_embedding_size", "nbr_atten_embedding_size",
    "dec_nbr_enc_size", "decoder_size", "decoder_layers", "bidirectional", "num_slots", "key_dim",
    "key_hidden_size", "slot_hidden_size", "leaky_relu_slope", "rbf_kernel", "rbf_scale",
    "rbf_temperature", "point_of_view", "sigma", "remove_y_mean", "use_context", "context_height",
    "context_width", "units", "neighbors", "bogus",
]
CONFIG_VALUES = st.one_of(
    st.sampled_from([0, 1, 2, 3, 51, 27, 64, 65, 1000, 1001, 4096, 4097, -1, 2**31, 2**63, 2**64, 2**70]),
    st.sampled_from([0.0, -0.0, 0.5, 1e-30, 1e-45, 1e30, 3e38, 1e300, -1.0, -1e30, 1.5]),
    st.sampled_from([True, False, None, "", "x", "l2", "squared", "rotate", "translate", "std",
                     "inverse_std", [], [1], {}, {"policy": "radius", "radius": 1e300},
                     {"policy": "radius", "radius": -1}, {"policy": "none"}, {"policy": "bogus"}]),
)


SIZE_KEYS = [
    "hist_steps", "fut_steps", "modes", "input_embedding_size", "encoder_size", "encoder_layers",
    "dyn_embedding_size", "nbr_atten_embedding_size", "dec_nbr_enc_size", "decoder_size",
    "decoder_layers", "num_slots", "key_dim", "key_hidden_size", "slot_hidden_size",
    "context_height", "context_width",
]


SLOPES = st.sampled_from([0.1, 0.0, -1.0, 1.0, 1e30, 3e38, -3e38, 1e39, 1e-45, 1e-30])
TYPED_VALUES = {
    "dt": st.sampled_from([0.2, 0.04, 1e-300, 5e-324, 1e300, 1.7e308]),
    "leaky_relu_slope": SLOPES,
    "rbf_scale": SLOPES,
    "rbf_temperature": SLOPES,
    "rbf_kernel": st.sampled_from(["l2", "squared"]),
    "point_of_view": st.sampled_from(["translate", "rotate"]),
    "sigma": st.sampled_from(["std", "inverse_std"]),
    "bidirectional": st.booleans(),
    "remove_y_mean": st.booleans(),
    "use_context": st.booleans(),
    "neighbors": st.sampled_from([{"policy": "all"}, {"policy": "none"}] + [
        {"policy": "radius", "radius": r} for r in (0.0, 1.0, 20.0, 1e-300, 1e300)]),
    "name": st.text(max_size=8),
    "units": st.sampled_from(["m", "ft", "", "\u00b5m"]),
    "format_version": st.just(1),
    "context_height": st.sampled_from([51, 52, 100, 660]),
    "context_width": st.sampled_from([27, 28, 60]),
}
SIZE_VALUES = mostly(st.integers(1, 9), st.sampled_from([0, 64, 65, 1000, 1001, 4096, 4097, -1, 2**63, 2**70]))


def config_value(key):
    return mostly(TYPED_VALUES.get(key, SIZE_VALUES), CONFIG_VALUES, one_in=4)


def config_params(c):
    """Number of weights of a full config (mirrors weights::tensor_layout), to skip huge ones;
    0 for configs the validation refuses anyway (a size that is no int in 0..=4096)."""
    if any(not isinstance(c.get(k, 1), int) or isinstance(c.get(k, 1), bool)
           or not 0 <= c.get(k, 1) <= 4096 for k in SIZE_KEYS):
        return 0
    def lin(i, o):
        return o * i + o

    def gru(i, h, layers, dirs):
        return sum(dirs * (3 * h * (i if layer == 0 else h * dirs) + 3 * h * h + 6 * h) for layer in range(layers))

    raw = c["encoder_layers"] * c["encoder_size"]
    s = c["slot_hidden_size"]
    total = lin(raw + 2, c["key_hidden_size"]) + lin(c["key_hidden_size"], c["key_dim"])
    total += c["num_slots"] * c["key_dim"]
    for i, o in ((raw * c["num_slots"], c["nbr_atten_embedding_size"]), (2 * c["num_slots"], c["dec_nbr_enc_size"])):
        total += lin(i, s) + lin(s, s) + lin(s, o)
    total += lin(2, c["input_embedding_size"]) + gru(c["input_embedding_size"], c["encoder_size"], c["encoder_layers"], 1)
    total += lin(raw, c["dyn_embedding_size"])
    ctx = 0
    if c.get("use_context"):
        def conv(n, k, st_):
            return 0 if n < k else (n - k) // st_ + 1
        h, w = c.get("context_height", 660), c.get("context_width", 60)
        h, w = conv(conv(h, 3, 2), 3, 2), conv(conv(w, 3, 2), 3, 2)
        h, w = conv(conv(h, 4, 4), 3, 2), conv(conv(w, 2, 2), 3, 2)
        ctx = 64
        total += 3 * 16 * 27 + 16 * 16 * 9 * 2 + 48 + lin(16 * h * w, 64)
    enc = c["nbr_atten_embedding_size"] + c["dyn_embedding_size"] + ctx
    dirs = 2 if c["bidirectional"] else 1
    per_mode = gru(enc + c["dec_nbr_enc_size"] + 2, c["decoder_size"], c["decoder_layers"], dirs)
    total += c["modes"] * (per_mode + lin(dirs * c["decoder_size"], 5)) + lin(enc, c["modes"])
    return total + (2 * c["fut_steps"] if c["remove_y_mean"] else 0)


@FUZZ
@given(data=st.data())
def test_fuzz_random_config(data):
    base = data.draw(st.sampled_from([{}, SMALL, TINY, dict(TINY, use_context=True, context_height=51, context_width=27)]))
    config = dict(base)
    for _ in range(data.draw(st.integers(1, 4))):
        key = data.draw(st.sampled_from(CONFIG_KEYS))
        config[key] = data.draw(config_value(key))
    seed = data.draw(st.one_of(st.integers(0, 10), st.sampled_from([None, -1, 2**64 - 1, 2**64, 2**70, 1.5, True, "1"])))
    full = dict(REFERENCE_CONFIG, **config)
    try:
        weights = config_params(full)
        cost = weights * max(1, full["hist_steps"] + full["fut_steps"] * full["modes"])
    except (TypeError, KeyError, ValueError):
        weights = cost = 0
    # Valid configs of more than ~2M weights legitimately allocate >100 MB: not run, unless over
    # the documented limit, where they must be refused before anything is allocated.
    if 2_000_000 < weights <= 1 << 25:
        return
    for fn in (mfp.Model.random, mfp.random_model_bytes):
        ok, out = attempt(fn, config, seed, names=("config", "seed"))
        if ok and fn is mfp.Model.random and cost < 50_000_000:
            check_model(out, data)
        if ok and fn is mfp.random_model_bytes:
            assert isinstance(out, bytes)


# ---- rasterize ---------------------------------------------------------------------------------

SIZES = st.one_of(st.integers(0, 80), st.sampled_from([-1, 2**16, 2**24 + 1, 2**32, 2**33, 2**63, 2**64, 2**70, 1.5, "60", None, True]))
FLOATS = mostly(
    st.sampled_from([0.1524, 1.0, 0.5, 2.0, 0.05, 1e-3, 30.0, np.float32(0.25), np.int64(2), 3]),
    st.sampled_from([0.0, -1.0, 1e-300, 5e-324, 1e300, math.inf, -math.inf, math.nan, None, "1", [1.0],
                     1 + 1j, True, 2**70]),
    one_in=3,
)


@FUZZ
@given(data=st.data())
def test_fuzz_rasterize(data):
    n = data.draw(st.integers(1, 4))
    steps = data.draw(st.integers(1, 6))
    hist = data.draw(some_array((n, steps, 2), values=data.draw(trajectories(n, steps))))
    kwargs = {}
    map_kind = data.draw(st.sampled_from(["none", "lanes", "occupancy", "both"]))
    if map_kind in ("lanes", "both"):
        lanes = [data.draw(array_input((data.draw(st.integers(0, 5)), 2))) for _ in range(data.draw(st.integers(0, 3)))]
        kwargs["lanes"] = [lanes, tuple(lanes), "lane", 5, [None], [[1, 2, 3]]][data.draw(st.integers(0, 5))]
        kwargs["lane_width"] = data.draw(FLOATS)
    if map_kind in ("occupancy", "both"):
        kwargs["occupancy"] = data.draw(array_input((data.draw(st.integers(0, 40)), data.draw(st.integers(0, 40)))))
        kwargs["map_origin"] = data.draw(st.sampled_from([(0.0, 0.0), (-20.0, -20.0), [1, 2], (math.nan, 0.0), (1e300, -1e300), (1.0,), (1, 2, 3), "xy", None, 5]))
        kwargs["map_resolution"] = data.draw(FLOATS)
    for key in ("height", "width"):
        if data.draw(st.booleans()):
            kwargs[key] = data.draw(SIZES)
    for key in ("resolution",):
        if data.draw(st.booleans()):
            kwargs[key] = data.draw(FLOATS)
    if data.draw(st.booleans()):
        kwargs["neighbors"] = data.draw(neighbors_input(n))
    if data.draw(st.booleans()):
        kwargs["headings"] = data.draw(headings_input(n))
    if data.draw(st.booleans()):
        kwargs["heading_up"] = data.draw(mostly(st.sampled_from([True, False, np.bool_(True)]),
                                                st.sampled_from([1, None, "yes"])))
    h = 660 if kwargs.get("height") is None else kwargs["height"]
    w = 60 if kwargs.get("width") is None else kwargs["width"]
    if isinstance(h, int) and isinstance(w, int) and h > 0 and w > 0 and not isinstance(h, bool):
        pixels = h * w
        # Legitimate crops of more than ~50 MB in total are not run; over the limits they must
        # be refused before anything is allocated.
        if 200_000 < pixels <= 1 << 24 or (pixels <= 1 << 24 and n * 3 * pixels > 50_000_000):
            return
    names = ("histories", "lanes", "occupancy", "map_origin", "map_resolution", "height", "width",
             "resolution", "neighbors", "headings", "heading_up", "lane_width")
    ok, out = attempt(mfp.rasterize, hist, names=names, **kwargs)
    if ok:
        assert not non_real(hist), "non-real histories were accepted"
        assert isinstance(out, np.ndarray) and out.dtype == np.uint8
        assert out.shape == (n_rows(hist), 3, h, w), out.shape
    ref = as_reference(hist)
    if ref is not None and not isinstance(kwargs.get("neighbors"), types.GeneratorType):
        ok2, out2 = attempt(mfp.rasterize, ref, names=names, **kwargs)
        assert ok == ok2, (out, out2)
        if ok:
            np.testing.assert_array_equal(out, out2)


# ---- regression tests: every finding of the fuzzing above, with its exact input -----------------

def raises(match, fn, *args, exc=ValueError, **kwargs):
    with pytest.raises(exc, match=match) as info:
        fn(*args, **kwargs)
    assert "\n" not in str(info.value)
    return str(info.value)


def field_view(a, pad="u1"):
    """`a` as the field of a structured array: strides that are no multiple of the item size."""
    rec = np.zeros(a.shape, dtype=[("v", a.dtype), ("pad", pad)])
    rec["v"] = a
    return rec["v"]


def unaligned(a):
    buf = np.zeros(a.nbytes + a.dtype.itemsize, dtype=np.uint8)
    u = np.ndarray(a.shape, dtype=a.dtype, buffer=buf, offset=1)
    u[...] = a
    return u


@pytest.mark.parametrize("pad", ["u1", "f4"])
def test_structured_field_views_are_read_correctly(pad):
    # Finding: rust-numpy divides byte strides by the item size, so a float64 field of a
    # structured array (strides 9 or 12 bytes per element) was read at the wrong offsets: its
    # histories came out as ~1e128 ("history position 0 lies 2.746e128 ...") or, worse, as
    # silently different numbers.
    hist = make_histories(3, H)
    view = field_view(hist, pad)
    assert view.strides[-1] % 8 != 0
    ref = MODEL.predict(hist)
    np.testing.assert_array_equal(MODEL.predict(view).means, ref.means)
    fut = make_futures(hist, T)
    np.testing.assert_array_equal(MODEL.log_likelihood(view, field_view(fut, pad)), MODEL.log_likelihood(hist, fut))
    given = MODEL.predict(hist, given={0: field_view(fut[0], pad)}, headings=field_view(np.zeros(3), pad))
    np.testing.assert_array_equal(given.means, MODEL.predict(hist, given={0: fut[0]}, headings=np.zeros(3)).means)
    img = mfp.rasterize(hist, height=60, width=30)
    np.testing.assert_array_equal(mfp.rasterize(view, height=60, width=30), img)
    for ctx in (np.arange(3 * 3 * CTX_H * CTX_W, dtype=np.float32).reshape(3, 3, CTX_H, CTX_W) % 256,):
        h = make_histories(3, CTX_MODEL.hist_steps)
        np.testing.assert_array_equal(
            CTX_MODEL.predict(h, context=field_view(ctx, pad)).means, CTX_MODEL.predict(h, context=ctx).means
        )


def test_unaligned_arrays_are_read_correctly():
    # Same cause: an array over a buffer at an odd offset was read through a misaligned pointer
    # (undefined behaviour in Rust; x86 happened to give the right numbers). Now copied first.
    hist = make_histories(3, H)
    for dtype in (np.float64, np.float32):
        np.testing.assert_array_equal(MODEL.predict(unaligned(hist.astype(dtype))).means,
                                      MODEL.predict(hist.astype(dtype)).means)


def test_complex_values_are_refused_whatever_the_container():
    # Finding: complex histories were refused as numpy arrays but, given as an `__array__`
    # object, a memoryview or inside an object array (numpy.complex128 elements), numpy cut them
    # to their real part with only a ComplexWarning and the prediction went ahead.
    hist = make_histories(2, H).astype(np.complex128) + 1j
    msg = r"histories: expected a real-valued float array .* got dtype complex128"
    raises(msg, MODEL.predict, ArrayLike(hist))
    raises(msg, MODEL.predict, memoryview(hist))
    raises(msg, MODEL.predict, hist.tolist())
    obj = make_histories(2, H).astype(object)
    obj[1, 2, 0] = np.complex128(1 + 2j)
    raises(r"histories: expected real numbers, element 16 \(flat index\) is a complex128", MODEL.predict, obj)
    fut = make_futures(make_histories(2, H), T).astype(np.complex64)
    raises(r"futures: expected a real-valued", MODEL.log_likelihood, make_histories(2, H), ArrayLike(fut))
    # Numeric strings are not parsed either.
    raises(r"histories: expected a real-valued float array .* got dtype <U", MODEL.predict,
           [[[str(x) for x in p] for p in a] for a in make_histories(2, H)])


@pytest.mark.parametrize("threads", [-1, 2**70, -(2**70), 2**64])
def test_threads_out_of_range_names_the_argument(threads):
    # Finding: pyo3's OverflowError ("can't convert negative int to unsigned", "int too big to
    # convert") did not say which argument was wrong.
    raises(r"threads: expected None, 0 \(all cores\) or 1 \(calling thread\), got -?\d+", MODEL.predict,
           make_histories(2, H), threads=threads)


def test_threads_wrong_type_is_a_type_error():
    raises(r"threads: .* got float", MODEL.predict, make_histories(2, H), threads=1.0, exc=TypeError)


def test_rasterize_huge_crops_are_refused_not_a_panic():
    # Finding: height * width wrapped around in usize: 2**32 x 2**32 passed the size check as 0
    # pixels and then indexed out of bounds (PanicException); height=2**63 made the output
    # `vec![0; n * 3 * h * w]` overflow (PanicException "capacity overflow"); and a crop of
    # 10**5 x 10**5 allocated 30 GB before the size check refused it (the process aborts).
    hist = np.zeros((1, 2, 2))
    hist[0, 0] = [-1.0, 0.0]
    for h, w in ((2**32, 2**32), (2**63, 1), (10**5, 10**5), (2**33, 2**31)):
        raises(rf"height, width: a crop of {h} x {w} pixels exceeds the limit of 16777216 pixels",
               mfp.rasterize, hist, height=h, width=w)
    # Many agents: the total is bounded too (2**31 bytes), before anything is allocated.
    raises(r"histories: 20000 crops of 3 x 4096 x 4096 exceed the limit of 2147483648 bytes",
           mfp.rasterize, np.zeros((20000, 1, 2)), height=4096, width=4096, neighbors=[[]] * 20000)


@pytest.mark.parametrize(
    "kwargs, match, exc",
    [
        ({"height": -1}, r"height: expected an integer number of pixels >= 1, got -1", ValueError),
        ({"width": 2**70}, r"width: expected an integer number of pixels >= 1", ValueError),
        ({"height": 0}, r"height: expected an integer number of pixels >= 1, got 0", ValueError),
        ({"width": 1.5}, r"width: expected an integer number of pixels, got float", TypeError),
        ({"resolution": float("nan")}, r"resolution: expected a positive number", ValueError),
        ({"lane_width": float("nan"), "lanes": [np.zeros((2, 2))]}, r"lane_width: expected a finite", ValueError),
    ],
)
def test_rasterize_bad_sizes_name_the_argument(kwargs, match, exc):
    # Finding: negative or huge sizes raised pyo3's OverflowError naming no argument.
    raises(match, mfp.rasterize, np.zeros((1, 2, 2)), exc=exc, **kwargs)


def test_rasterize_map_origin_is_any_pair():
    # Finding: map_origin=[x, y] (a Sequence[float], as the stub says) raised "'list' object
    # cannot be converted to 'PyTuple'"; a 1-tuple raised "expected tuple of length 2, but got
    # tuple of length 1" without naming the argument; NaN origins silently gave an empty map.
    hist = np.zeros((1, 2, 2))
    grid = np.full((10, 10), 200, np.uint8)
    kw = dict(occupancy=grid, map_resolution=1.0, height=60, width=30, resolution=1.0)
    ref = mfp.rasterize(hist, map_origin=(-5.0, -5.0), **kw)
    np.testing.assert_array_equal(mfp.rasterize(hist, map_origin=[-5, -5], **kw), ref)
    np.testing.assert_array_equal(mfp.rasterize(hist, map_origin=np.array([-5.0, -5.0]), **kw), ref)
    raises(r"map_origin: expected a finite \(x, y\) pair, got \(1.0,\)", mfp.rasterize, hist, map_origin=(1.0,), **kw)
    raises(r"map_origin: expected a finite \(x, y\) pair", mfp.rasterize, hist, map_origin=(np.nan, 0.0), **kw)
    raises(r"map_resolution: expected a positive number", mfp.rasterize, hist,
           map_origin=(0, 0), **dict(kw, map_resolution=float("nan")))


def test_rasterize_refuses_non_finite_inputs():
    # Finding: NaN / inf histories, lane points and occupancy pixels were silently not drawn
    # (a crop whose agent is at NaN is blank), unlike everywhere else in the API.
    hist = np.zeros((2, 3, 2))
    bad = hist.copy()
    bad[1, 2, 0] = np.nan
    raises(r"histories: agent 1, step 2 is not finite", mfp.rasterize, bad, height=60, width=30)
    raises(r"lanes\[1\]: point 1 is not finite", mfp.rasterize, hist, height=60, width=30,
           lanes=[np.zeros((2, 2)), np.array([[0.0, 0.0], [np.inf, 1.0]])])
    grid = np.zeros((4, 5))
    grid[2, 3] = np.nan
    raises(r"occupancy: pixel \(2, 3\) is not finite", mfp.rasterize, hist, height=60, width=30,
           occupancy=grid, map_origin=(0, 0), map_resolution=1.0)


def test_rasterize_many_agents_that_see_each_other_are_refused():
    # Not a crash before (the core stops building neighbour lists past its edge budget), but the
    # refusal came after O(N**2) work and told a rasterize caller to "use a radius policy";
    # now it is refused up front, naming `neighbors`.
    raises(r"neighbors: 3000 agents that all see each other exceed the limit of 4194304 neighbour edges",
           mfp.rasterize, np.zeros((3000, 1, 2)), height=60, width=30)
    img = mfp.rasterize(np.zeros((3000, 1, 2)), height=60, width=30, neighbors=[[]] * 3000)
    assert img.shape == (3000, 3, 60, 30)


def test_random_models_of_absurd_size_are_refused():
    # Finding: every size of this config is within its bound, but together they are 1.4e11
    # weights: Model.random and random_model_bytes tried to allocate them and the failed
    # allocation aborted the interpreter.
    config = dict(SMALL, modes=64, decoder_size=4096, decoder_layers=8)
    for fn in (mfp.Model.random, mfp.random_model_bytes):
        raises(r"config: a model of 141\d{9} weights exceeds the limit of 33554432 weights", fn, config)
    # The reference architecture and a generous one stay fine.
    assert mfp.Model.random(dict(SMALL, decoder_size=512)).modes == 3


def test_scenes_over_the_core_edge_limit_are_refused_up_front():
    # Finding (minor): the binding's limit was 2**24 edges, the core's 2**22, so 2100 agents
    # that all see each other (4,407,900 edges) passed the binding's check and were refused
    # later by the core as "invalid argument `neighbors`", although no neighbors were given.
    hist = make_histories(2100, H)
    raises(r"histories: a scene of 2100 agents with 4407900 neighbour edges .* exceeds the limit of 4194304",
           MODEL.predict, hist)
    raises(r"histories: a scene of 2100 agents", MODEL.log_likelihood, hist, make_futures(hist, T))


def test_the_radius_policy_counts_edges_with_the_cores_search():
    # A dense crowd under the radius policy is refused before any work, with the edge count of
    # the core's own (grid) search; a wide sparse crowd of the same size is not.
    model = mfp.Model.random(dict(SMALL, neighbors={"policy": "radius", "radius": 10.0}), seed=3)
    dense = np.zeros((2100, H, 2)) + np.linspace(0.0, 1.0, H)[None, :, None]
    raises(r"histories: a scene of 2100 agents with too many neighbour edges .* exceeds the limit of 4194304",
           model.predict, dense)
    sparse = dense.copy()
    sparse[:, :, 0] += 100.0 * np.arange(2100)[:, None]
    pred = model.predict(sparse, rollout="independent", threads=1)
    assert pred.n_agents == 2100 and np.isfinite(pred.means).all()


def test_futures_far_from_the_agent_are_refused():
    # Finding: futures 1e300 from the agent's current position were accepted; the network was
    # fed f32 infinities and log_likelihood returned -inf (the maths is finite).
    hist = np.full((1, H, 2), 1e300)
    fut = np.zeros((1, T, 2), dtype=np.int8)
    msg = r"futures.*agent 0: future position 0 lies 1\.414e300 from the agent's current position"
    for fn in (MODEL.log_likelihood, MODEL.marginal_log_density, MODEL.mode_posterior):
        raises(msg, fn, hist, fut)
    hist = make_histories(2, H)
    far = make_futures(hist, T)
    far[1, 5] += 1e30
    raises(r"futures.*agent 1: future position 5 lies 1\.414e30", MODEL.log_likelihood, hist, far)
    raises(r"futures.*agent 1: future position 5", MODEL.conditional_log_likelihood, hist, far, {0: far[0]})
    raises(r"given.*agent 1: future position 5 lies 1\.414e30", MODEL.predict, hist, given={1: far[1]})


def patched_model(name, index, value):
    """SMALL's model file with one f32 weight replaced."""
    data = mfp.random_model_bytes(SMALL, seed=0)
    header, body = header_of(data)
    body = bytearray(body)
    start = header[name]["data_offsets"][0] + 4 * index
    body[start : start + 4] = struct.pack("<f", value)
    return mfp.Model.from_bytes(with_header(header, bytes(body)))


def test_overflowing_weights_are_an_error_not_infinities():
    # Finding: a model file with finite but huge weights (here the raw log-sigma bias of mode
    # 0) loaded fine, and predict returned inf covariances, log_likelihood -inf: silent garbage.
    hist = make_histories(2, H)
    model = patched_model("op.0.bias", 2, -400.0)
    msg = r'model "small-k3": agent 0: the covariance of mode 0, step 0 is not finite'
    raises(msg, model.predict, hist, exc=mfp.ModelError)
    raises(r"scenes\[0\]: " + msg, model.predict_many, [hist])
    model = patched_model("op.0.bias", 2, 3.4e38)
    raises(r'model "small-k3": agent 0: the trajectory log-likelihood is not finite', model.log_likelihood,
           hist, make_futures(hist, T), exc=mfp.ModelError)
