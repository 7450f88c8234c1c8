"""Issue 6: fuzzing in the CI suite (short; `bench/fuzz.py --seconds N` runs the long version).

hypothesis draws arrays of any shape, dtype and memory layout: a valid image gives a list without codes
(random contents hold none), anything else raises ImageFormatError - never another exception. Then a fixed,
seeded slice of bench/fuzz.py's generators (mutated real photos, mutated files, segno codes with random
payloads and flipped modules, frames without a code): no crash, no false code, no wrong code.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import qrreader

from bench import fuzz

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

DTYPES = st.one_of(st.just(np.dtype(np.uint8)), hnp.integer_dtypes(), hnp.unsigned_integer_dtypes(),
                   hnp.floating_dtypes(), hnp.boolean_dtypes(), hnp.complex_number_dtypes())
LAYOUTS = ["as is", "fortran", "reversed", "transposed", "strided", "read-only"]


def relayout(a, how):
    if a.ndim < 2 or how == "as is":
        return a
    if how == "fortran":
        return np.asfortranarray(a)
    if how == "reversed":
        return a[::-1, ::-1]
    if how == "transposed":
        return a.swapaxes(0, 1)
    if how == "strided":
        return np.repeat(a, 2, axis=1)[:, ::2]
    a = a.copy()
    a.setflags(write=False)
    return a


def check_array(reader, a):
    valid = fuzz.is_valid_image(a)
    if valid:
        before = a.copy()
        assert reader.decode(a) == []
        assert np.array_equal(a, before)
    else:
        with pytest.raises(qrreader.ImageFormatError):
            reader.decode(a)


@SETTINGS
@given(a=hnp.arrays(DTYPES, hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=40)),
       how=st.sampled_from(LAYOUTS))
def test_any_array_is_read_or_rejected_with_image_format_error(numpy_reader, a, how):
    check_array(numpy_reader, relayout(a, how))


@SETTINGS
@given(shape=st.tuples(st.integers(1, 200), st.integers(1, 200)), channels=st.sampled_from([None, 1, 3, 4]),
       block=st.integers(1, 9), seed=st.integers(0, 2 ** 32 - 1), how=st.sampled_from(LAYOUTS))
def test_valid_images_of_random_blocks_give_no_code(opencl_reader, shape, channels, block, seed, how):
    """uint8 images of random blocks (the texture that makes finder-like runs), both backends' shapes."""
    rng = np.random.default_rng(seed)
    full = shape + (() if channels is None else (channels,))
    small = rng.integers(0, 256, (-(-shape[0] // block), -(-shape[1] // block)) + full[2:], dtype=np.uint8)
    img = np.ascontiguousarray(small.repeat(block, 0).repeat(block, 1)[:shape[0], :shape[1]])
    check_array(opencl_reader, relayout(img, how))


@pytest.fixture(scope="module")
def sources(opencl_reader):
    photos, empty = fuzz.load_sources(None)
    photos, dropped = fuzz.baseline(photos, opencl_reader)
    assert not dropped, f"real photos already misread: {dropped}"
    return {"photos": photos, "empty": empty}


@pytest.mark.parametrize("kind", [k for k in fuzz.KINDS if k != "arrays"])
def test_seeded_fuzz_slice(opencl_reader, sources, kind):
    """40 inputs per kind, seed 0 (10-20 s in all on a shared 2-core VM); the failures name the case to replay
    with `bench/fuzz.py --replay KIND:0:I`."""
    report = fuzz.run(count=40, seed=0, kinds=(kind,), reader=opencl_reader, sources=sources)
    s = report["total"]
    bad = [f for f in report["failures"] if f["status"] != "ok"]
    assert s["tried"] == 40 and s["crash"] == s["false_code"] == s["wrong_code"] == 0, bad
    if kind in ("photos", "codes"):
        assert s["codes_read"] > 5, "the mutations left nothing readable: the fuzz would test nothing"
