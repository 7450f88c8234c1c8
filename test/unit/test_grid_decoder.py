"""The grid decoder (qrreader.qr, issue 27): segno-made codes of every version, level, mask and mode read from their
module grids; errors up to each block's capacity corrected and past it refused; the texts ZBar gives the same
symbols rendered; bit streams that break the standard refused; Micro QR refused cleanly."""
import numpy as np
import pytest
import segno

from qrreader.errors import GridDecodeError
from qrreader.qr import decode_grid, read_grid
from qrreader.qr import bch, layout, segments
from qrreader.qr.blocks import blocks
from qrreader.qr.decode import NO_FORMAT, NOT_A_SIZE, UNCORRECTABLE, WRONG_VERSION, BAD_SEGMENT
from qrreader.qr.rs import EXP, LOG

from conftest import compiled_and_interpreted

LEVELS = "LMQH"


def grid(q) -> np.ndarray:
    return np.array(q.matrix, bool)


def qr(content, **kw):
    kw.setdefault("boost_error", False)
    return segno.make_qr(content, **kw)


# ---- a test-side encoder of raw bit streams (FNC1, Hanzi, bad streams): our own layout, checked against segno below

def _mul(a, b):
    return 0 if a == 0 or b == 0 else int(EXP[LOG[a] + LOG[b]])


def rs_ec(data, nsym):
    g = [1]
    for i in range(nsym):
        ng = [0] * (len(g) + 1)
        for k, c in enumerate(g):
            ng[k] ^= c
            ng[k + 1] ^= _mul(c, int(EXP[i]))
        g = ng
    msg = list(data) + [0] * nsym
    for i in range(len(data)):
        c = msg[i]
        if c:
            for k in range(1, len(g)):
                msg[i + k] ^= _mul(g[k], c)
    return msg[len(data):]


def make_grid(version: int, level: str, mask: int, bits: str) -> np.ndarray:
    """A symbol holding the bit string `bits` (terminator, padding and error correction added here)."""
    b = blocks(version, level)
    size = 17 + 4 * version
    ndata = int(sum(ln - b.ec for ln in b.lengths))
    bits = bits + "0" * min(4, 8 * ndata - len(bits))
    bits += "0" * (-len(bits) % 8)
    assert len(bits) <= 8 * ndata, "stream too long for the symbol"
    data = [int(bits[i:i + 8], 2) for i in range(0, len(bits), 8)]
    data += [0xEC, 0x11] * ((ndata - len(data)) // 2 + 1)
    data = data[:ndata]
    cw = np.zeros(len(b.order), np.uint8)
    pos = 0
    for off, ln in zip(b.offsets, b.lengths):
        d = data[pos:pos + ln - b.ec]
        pos += ln - b.ec
        cw[off:off + ln] = d + rs_ec(d, b.ec)
    stream = cw[b.order]
    sbits = np.unpackbits(stream)
    order = layout.data_order(size)
    g = np.zeros(size * size, np.uint8)
    g[order[:len(sbits)]] = sbits
    g[order] ^= layout.data_masks(size)[mask]
    g = g.reshape(size, size).astype(bool)
    m, d = layout.function_patterns(size)
    g[m] = d[m]
    word = int(bch.FORMAT_WORDS[bch.LEVELS.index(level) << 3 | mask])
    wbits = [(word >> (14 - k)) & 1 for k in range(15)]
    for rows, cols in layout.format_positions(size):
        g[rows, cols] = wbits
    g[size - 8, 8] = True
    if version >= 7:
        vword = int(bch.VERSION_WORDS[version - 7])
        vbits = [(vword >> (17 - k)) & 1 for k in range(18)]
        for rows, cols in layout.version_positions(size):
            g[rows, cols] = vbits
    return g


def field(value: int, n: int) -> str:
    return format(value, f"0{n}b")


def byte_segment(data: bytes, count_bits=8) -> str:
    return "0100" + field(len(data), count_bits) + "".join(field(c, 8) for c in data)


def alnum_segment(text: str, count_bits=9) -> str:
    chars = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ $%*+-./:"
    out = "0010" + field(len(text), count_bits)
    for i in range(0, len(text) - 1, 2):
        out += field(45 * chars.index(text[i]) + chars.index(text[i + 1]), 11)
    if len(text) % 2:
        out += field(chars.index(text[-1]), 6)
    return out


# ---- the standard's tables against segno's

def test_block_table_matches_segnos():
    from segno import consts
    for v in range(1, 41):
        for lv in LEVELS:
            b = blocks(v, lv)
            ecs = consts.ECC[v][consts.ERROR_MAPPING[lv]]
            expect = [(e.num_total, e.num_data) for e in ecs for _ in range(e.num_blocks)]
            assert [(int(n), int(n) - b.ec) for n in b.lengths] == expect, (v, lv)


def test_alignment_and_format_words_match_segnos():
    from segno import consts
    assert layout.alignment_positions(21) == []
    for v in range(2, 41):                     # segno's table starts at version 2
        assert layout.alignment_positions(17 + 4 * v) == list(consts.ALIGNMENT_POS[v - 2]), v
    assert sorted(bch.FORMAT_WORDS.tolist()) == sorted(consts.FORMAT_INFO)
    assert bch.VERSION_WORDS.tolist() == list(consts.VERSION_INFO)


def test_the_test_encoder_makes_segnos_symbol():
    """make_grid (used below for streams segno cannot make) lays out a symbol exactly as segno does."""
    q = qr("HELLO WORLD", version=3, error="q", mask=5)
    bits = alnum_segment("HELLO WORLD")
    assert np.array_equal(make_grid(3, "Q", 5, bits), grid(q))


# ---- every version, level, mask and mode

@pytest.mark.parametrize("version", range(1, 41))
def test_every_version_and_level_reads(version):
    for lv in LEVELS:
        content = f"{version:02d}{LEVELS.index(lv)}" + "5" * (7 * version)     # fits even version 1-H
        q = qr(content, version=version, error=lv.lower())
        got = decode_grid(grid(q))
        assert (got.text, got.data, got.version, got.level, got.mask) == \
            (content, content.encode(), version, lv, q.mask), (version, lv)
        assert got.errors == 0 and not got.mirrored


@pytest.mark.parametrize("mask", range(8))
def test_every_mask_reads(mask):
    for version in (1, 7, 23):
        q = qr("mask test", version=version, error="m", mask=mask)
        got = decode_grid(grid(q))
        assert (got.text, got.mask) == ("mask test", mask)


MODES = {
    "numeric": (dict(content="01234567890123456789012"), b"01234567890123456789012", "01234567890123456789012"),
    "alphanumeric": (dict(content="HTTP://EXAMPLE.COM/ $%*+-./:"), b"HTTP://EXAMPLE.COM/ $%*+-./:",
                     "HTTP://EXAMPLE.COM/ $%*+-./:"),
    "byte": (dict(content="a byte segment, lower case"), b"a byte segment, lower case", "a byte segment, lower case"),
    "kanji": (dict(content="漢字のテキスト", mode="kanji"), "漢字のテキスト".encode("shift_jis"), "漢字のテキスト"),
    "hanzi": (dict(content="汉字文本", mode="hanzi"), "汉字文本".encode("gb2312"), "汉字文本"),
    "ECI UTF-8": (dict(content="Grüße €, 世界 ✓", encoding="utf-8", eci=True), "Grüße €, 世界 ✓".encode(),
                  "Grüße €, 世界 ✓"),
    "ECI Shift-JIS": (dict(content="テキスト", encoding="shift_jis", eci=True), "テキスト".encode("shift_jis"), "テキスト"),
    "ECI ISO 8859-1": (dict(content="Grüße, Ærø", encoding="latin-1", eci=True), "Grüße, Ærø".encode("latin-1"),
                       "Grüße, Ærø"),
    "UTF-8 without ECI": (dict(content="Grüße €".encode(), mode="byte"), "Grüße €".encode(), "Grüße €"),
}


@pytest.mark.parametrize("name", MODES)
def test_every_mode_reads(name):
    kw, data, text = MODES[name]
    got = decode_grid(grid(qr(**kw)))
    assert (got.data, got.text) == (data, text)
    if name == "ECI UTF-8":
        assert got.eci == 26


def test_mixed_segments_read_in_order():
    q = segno.make_qr("0123456789ABCDEFGHIJ abc 漢字", boost_error=False)   # segno picks several modes
    got = decode_grid(grid(q))
    assert got.text == "0123456789ABCDEFGHIJ abc 漢字"


def test_structured_append_parts_say_their_place():
    seq = segno.make_sequence("a message long enough to need several symbols " * 8, symbol_count=4)
    parts = [decode_grid(grid(q)) for q in seq]
    assert [p.structured_append.index for p in parts] == [0, 1, 2, 3]
    assert {p.structured_append.total for p in parts} == {4}
    assert len({p.structured_append.parity for p in parts}) == 1
    assert "".join(p.text for p in parts) == "a message long enough to need several symbols " * 8


def test_fnc1_gs1_turns_percent_into_group_separators():
    bits = "0101" + alnum_segment("01%10%%X")
    got = decode_grid(make_grid(2, "M", 3, bits))
    assert (got.fnc1, got.data, got.text) == ("GS1", b"01\x1d10%X", "01\x1d10%X")


def test_fnc1_aim_starts_with_its_application_indicator():
    got = decode_grid(make_grid(2, "M", 3, "1001" + field(37, 8) + byte_segment(b"hello")))
    assert (got.fnc1, got.text) == ("AIM", "37hello")
    got = decode_grid(make_grid(2, "M", 3, "1001" + field(ord("A") + 100, 8) + byte_segment(b"hi")))
    assert got.text == "Ahi"


def test_mirrored_grids_read_transposed():
    q = qr("seen from behind", version=4)
    with pytest.raises(GridDecodeError):
        read_or_raise(grid(q).T)
    got = decode_grid(grid(q).T)
    assert (got.text, got.mirrored) == ("seen from behind", True)


def read_or_raise(g):
    got, why = read_grid(g)
    if got is None:
        raise GridDecodeError(why)
    return got


# ---- error correction: up to capacity, and no further

def flip_codewords(g, version, level, per_block, rng, erase=0):
    """g with `per_block` codewords of every block changed (one bit each) and `erase` more per block marked
    erased (and garbled): (grid, erased modules)."""
    size = g.shape[0]
    b = blocks(version, level)
    order = layout.data_order(size)
    where = np.empty(len(b.order), np.int64)
    where[b.order] = np.arange(len(b.order))          # position in the blocks -> index in the symbol's stream
    flat = g.copy().ravel()
    erased = np.zeros(size * size, bool)
    for off, ln in zip(b.offsets, b.lengths):
        picks = rng.choice(int(ln), per_block + erase, replace=False) + off
        for k, p in enumerate(picks):
            mods = order[8 * where[p]:8 * where[p] + 8]
            if k < per_block:
                flat[mods[rng.integers(8)]] ^= True
            else:
                flat[mods] = rng.integers(0, 2, 8).astype(bool)
                erased[mods] = True
    return flat.reshape(size, size), erased.reshape(size, size)


@pytest.mark.parametrize("version,level", [(1, "L"), (1, "M"), (1, "H"), (2, "L"), (3, "L"), (5, "M"), (9, "Q"),
                                           (16, "H"), (27, "L"), (40, "H")])
def test_errors_up_to_capacity_are_corrected_and_past_it_refused(version, level):
    rng = np.random.default_rng(version)
    q = qr("CAPACITY", version=version, error=level.lower())
    b = blocks(version, level)
    cap = (b.ec - b.protection) // 2
    for trial in range(6):
        g, _ = flip_codewords(grid(q), version, level, cap, rng)
        got = decode_grid(g)
        assert got.text == "CAPACITY" and got.errors == cap * len(b.lengths)
        g, _ = flip_codewords(grid(q), version, level, cap + 1, rng)
        assert read_grid(g) == (None, UNCORRECTABLE)


def test_erasures_stretch_the_capacity():
    rng = np.random.default_rng(3)
    q = qr("erasures", version=5, error="m")
    b = blocks(5, "M")                                 # 24 ec codewords a block: 12 errors, or 6 + 12 erasures
    g, er = flip_codewords(grid(q), 5, "M", 6, rng, erase=12)
    assert read_grid(g)[0] is None                     # as errors, 6 + up to 12: past capacity
    assert read_grid(g, er)[0].text == "erasures"
    g, er = flip_codewords(grid(q), 5, "M", 6, rng, erase=13)
    assert read_grid(g, er) == (None, UNCORRECTABLE)


# ---- what is not a code is refused

def test_micro_qr_and_odd_sizes_are_refused_cleanly():
    micro = grid(segno.make_micro("12345"))
    for g in (micro, np.zeros((22, 22), bool), np.zeros((181, 181), bool)):
        with pytest.raises(GridDecodeError, match="not a QR code size"):
            decode_grid(g)
    with pytest.raises(GridDecodeError, match="square"):
        decode_grid(np.zeros((21, 25), bool))


def test_the_reasons():
    g = grid(qr("reasons", version=8))
    blank = g.copy()
    for rows, cols in layout.format_positions(g.shape[0]):
        blank[rows, cols] = np.array([1, 0] * 8)[:15].astype(bool) ^ True
    assert read_grid(blank) == (None, NO_FORMAT)
    other = make_grid(8, "M", 0, byte_segment(b"x"))
    vword = int(bch.VERSION_WORDS[9 - 7])             # version 9's information on a version 8 symbol
    for rows, cols in layout.version_positions(other.shape[0]):
        other[rows, cols] = [(vword >> (17 - k)) & 1 for k in range(18)]
    assert read_grid(other) == (None, WRONG_VERSION)
    assert read_grid(make_grid(2, "M", 0, "1111" + "0" * 20)) == (None, BAD_SEGMENT)        # mode 15
    assert read_grid(make_grid(2, "M", 0, "0001" + field(3, 10) + field(1000, 10))) == (None, BAD_SEGMENT)
    assert read_grid(make_grid(1, "L", 0, "0100" + field(200, 8) + "0" * 64)) == (None, BAD_SEGMENT)
    with pytest.raises(GridDecodeError, match="Reed-Solomon"):
        decode_grid(flip_codewords(g, 8, "M", 20, np.random.default_rng(1))[0])


def test_random_grids_never_read():
    """A small lane of bench/fuzz.py's grids kind: random modules with the function patterns drawn, at every size."""
    rng = np.random.default_rng(7)
    read = 0
    for k in range(4000):
        size = 21 + 4 * (k % 40)
        g = rng.integers(0, 2, (size, size)).astype(bool)
        m, d = layout.function_patterns(size)
        g[m] = d[m]
        read += read_grid(g)[0] is not None
    assert read == 0


# ---- the same texts as ZBar's on the rendered symbols

ZBAR_CASES = [
    dict(content="plain ASCII, with \\ and ~"),
    dict(content="Grüße".encode("latin-1"), mode="byte"),
    dict(content="Grüße €".encode("utf-8"), mode="byte"),
    dict(content="テキスト".encode("shift_jis"), mode="byte"),
    dict(content="漢字のテキスト", mode="kanji"),
    dict(content="\ufeffwith a byte order mark".encode("utf-8"), mode="byte"),
    dict(content="Ærø", encoding="latin-1", eci=True),
    dict(content="中文".encode("big5"), mode="byte"),
    dict(content=bytes(range(256)), mode="byte"),
    dict(content="0123456789" * 9),
    dict(content="MIXED 12345 mixed ÄÖ 漢字"),
]


@pytest.mark.parametrize("case", range(len(ZBAR_CASES)))
def test_texts_and_bytes_are_zbars(case):
    """The text and payload are what the reader's ZBar route gives for the same symbol (zbar.ZBar on its render),
    except where ZBar's binary mode converts ECI text: the payload stays the symbol's bytes."""
    import cv2
    from qrreader.zbar import ZBar
    q = qr(**ZBAR_CASES[case])
    img = np.kron(np.pad(~grid(q), 4, constant_values=True).astype(np.uint8) * 255, np.ones((4, 4), np.uint8))
    ztext, zdata, _ = ZBar().read(cv2.copyMakeBorder(img, 0, 0, 0, 0, cv2.BORDER_CONSTANT))
    got = decode_grid(grid(q))
    assert got.text == ztext
    if got.eci is None and not got.data.startswith(b"\xef\xbb\xbf"):   # ZBar's ASCII text loses the BOM
        assert got.data == zdata


# ---- compiled and interpreted

def test_the_decoder_reads_the_same_interpreted(tmp_path):
    """NUMBA_DISABLE_JIT=1: the compiled functions (rs, segments, bch, the codeword gather) run as Python and give
    the same answers, errors and erasures included."""
    script = (
        "import json, numpy as np, segno\n"
        "from qrreader.qr import read_grid\n"
        "from qrreader import jit\n"
        "rng = np.random.default_rng(5)\n"
        "out = [jit.compiled()]\n"
        "for v in (1, 6, 12):\n"
        "    g = np.array(segno.make_qr('interp%d' % v, version=v, error='q', boost_error=False).matrix, bool)\n"
        "    for k in range(12):\n"
        "        h = g.copy(); idx = rng.integers(0, h.size, k * 3); h.flat[idx] ^= True\n"
        "        er = np.zeros_like(h); er.flat[rng.integers(0, h.size, k)] = True\n"
        "        for e in (None, er):\n"
        "            got, why = read_grid(h, e)\n"
        "            out.append([why, None if got is None else [got.text, got.errors]])\n"
        "print(json.dumps(out))\n")
    compiled, interpreted = compiled_and_interpreted(script, tmp_path)
    assert compiled == interpreted
    assert any(r[1] is not None and r[1][1] > 0 for r in compiled)        # corrections happened
    assert any(r[1] is None for r in compiled)                             # and refusals
