// Finder-pattern line scan (stage 2): rows and columns in one launch. Two forms of it: finder_scan on the
// dark image, one byte a pixel (GPUs), and scan_bits on it packed 64 px a word (CPUs), which
// threshold_cols_pack writes beside the dark image. Runs are measured on the fly; whenever
// a run ends the last five runs are tested for 1:1:3:1:1 in integers (see src/qrreader/scan.py, the NumPy
// reference that computes the same hits). Both polarities in one pass: pol = 0 when the window starts dark,
// 1 when it starts light.
//
// Work-items: rows first (h * nseg_r of them), then columns (w * nseg_c). A line can be cut into segments of
// seg pixels (GPUs); the work-item of segment [a, b) reports the hits whose fifth run ends at a boundary in
// (a, b] (b = n: the line's end). It starts at the fifth run boundary at or before a (found by walking back),
// so that it knows the five runs before its first boundary, exactly as a scan from the line's start would.
// One segment per line (seg >= n) is the plain sequential scan (CPU devices use scan_bits instead).
// Columns are read from cols_src at x * cols_line + y * cols_step (the image itself: line 1, step width);
// contiguous lines (rows) skip equal pixels eight at a time.
// threshold_cols_pack (CPU devices): the column threshold, 16 columns a work-item in int8 vectors walking
// down the rows, writes the dark image, its rows packed 8 px a byte and its columns 64 rows a word; on
// those scan_bits finds each line's run boundaries 64 px at a time (one shift and xor), visiting them lowest
// first. (Measured on the 2-core dev VM, 1080p: the threshold + column scan fused, then a byte-wise row
// scan, 4.2-4.9 ms of kernels; packed rows 3.8-4.4; packed rows and columns 3.6-3.9.)
// Hits are compacted into one buffer through an atomic counter (reset by box_rows): (line id, pos2, total
// width, pol), line id = y for rows and height + x for columns. Each work-item keeps its first max_hits; the
// host sorts by (line id, pos2) and keeps the first max_hits of each line, as the NumPy reference does.
// When more hits than `capacity` arrive the counter still counts them all and the host runs again with a
// larger buffer.

// 1:1:3:1:1 test of five run lengths in integers; the total width, or 0 when they do not pass
inline int finder_test(const int l0, const int l1, const int l2, const int l3, const int l4,
                       const int tol1, const int tolc)
{
    const int t = l0 + l1 + l2 + l3 + l4;
    const int ok = t >= 7
        && abs(70 * l2 - 30 * t) <= tolc * t
        && abs(70 * l0 - 10 * t) <= tol1 * t
        && abs(70 * l1 - 10 * t) <= tol1 * t
        && abs(70 * l3 - 10 * t) <= tol1 * t
        && abs(70 * l4 - 10 * t) <= tol1 * t;
    return ok ? t : 0;
}

inline void emit_hit(__global int *counter, __global int4 *hits, const int capacity, const int id,
                     const int pos2, const int t, const int pol)
{
    const int k = atomic_inc(counter);
    if (k < capacity) hits[k] = (int4)(id, pos2, t, pol);
}

// hits of the segment [a, b) of one line p[0], p[step], ..., p[(n - 1) step] (see above)
inline void scan_segment(__global const uchar *p, const int step, const int n, const int a, const int b,
                         const int id, const int tol1, const int tolc, const int max_hits,
                         __global int *counter, __global int4 *hits, const int capacity)
{
    // start: the fifth run boundary at or before a (position 0 counts as one)
    int q = 0;
    {
        int seen = 0;
        for (int i = a; i >= 1; --i) {
            const uchar v = p[(size_t)i * step];
#ifndef QR_NO_SKIP8
            // contiguous lines: p[i - 8 .. i] all equal means no boundary at i - 7 .. i
            if (step == 1 && i >= 8 && !any(vload8(0, p + i - 8) != (uchar8)v)) { i -= 7; continue; }
#endif
            if (v != p[(size_t)(i - 1) * step]) {
                if (++seen == 5) { q = i; break; }
            }
        }
    }
    int l0 = 0, l1 = 0, l2 = 0, l3 = 0, l4 = 0;   // the last five run lengths, l4 the newest
    int nruns = 0, found = 0;
    uchar cur = p[(size_t)q * step];               // 0 or 1
    int run_start = q;
    const int lim = min(b, n - 1);    // last real pixel to look at (b = n: the last segment also reports
                                      // the virtual boundary at n)
    int i = q + 1;
    for (;;) {
        // next boundary: the first pixel from i on that differs from cur
#ifndef QR_NO_SKIP8     // defined only to measure what skipping eight pixels at a time buys
        if (step == 1) {
            const ulong pat = cur ? 0x0101010101010101UL : 0UL;
            while (i + 7 <= lim) {
                const ulong x = as_ulong(vload8(0, p + i)) ^ pat;
                if (x != 0) {
#ifdef __ENDIAN_LITTLE__
                    i += (int)(popcount((x & (~x + 1UL)) - 1UL) >> 3);   // lowest set byte = first in memory
#else
                    i += (int)(clz(x) >> 3);
#endif
                    break;
                }
                i += 8;
            }
        }
#endif
        while (i <= lim && p[(size_t)i * step] == cur) ++i;
        if (i > b) break;
        // the run [run_start, i) of colour cur has ended (at a pixel of the other colour, or at the line's end)
        l0 = l1; l1 = l2; l2 = l3; l3 = l4; l4 = i - run_start;
        if (++nruns >= 5 && i > a) {
            const int t = finder_test(l0, l1, l2, l3, l4, tol1, tolc);
            if (t && found < max_hits) {
                // centre run [run_start - l3 - l2, run_start - l3); the oldest run has the newest's colour
                emit_hit(counter, hits, capacity, id, 2 * (run_start - l3) - l2, t, 1 - (int)cur);
                ++found;
            }
        }
        cur ^= 1;
        run_start = i;
        ++i;
    }
}

__kernel void finder_scan(__global const uchar *dark, __global const uchar *cols_src,
                          const int width, const int height, const int cols_line, const int cols_step,
                          const int seg_r, const int seg_c, const int do_rows, const int do_cols,
                          const int tol1, const int tolc, const int max_hits,
                          __global int *counter, __global int4 *hits, const int capacity)
{
    const int gid = get_global_id(0);
    const int nseg_r = (width + seg_r - 1) / seg_r;
    const int nseg_c = (height + seg_c - 1) / seg_c;
    const int nrow_items = do_rows ? height * nseg_r : 0;
    const int ncol_items = do_cols ? width * nseg_c : 0;
    if (gid >= nrow_items + ncol_items) return;
    if (gid < nrow_items) {
        const int y = gid % height;
        const int a = (gid / height) * seg_r;
        scan_segment(dark + (size_t)y * width, 1, width, a, min(a + seg_r, width), y, tol1, tolc, max_hits,
                     counter, hits, capacity);
    } else {
        const int g = gid - nrow_items;
        const int x = g % width;                   // adjacent work-items: adjacent columns (coalesced)
        const int a = (g / width) * seg_c;
        scan_segment(cols_src + (size_t)x * cols_line, cols_step, height, a, min(a + seg_c, height),
                     height + x, tol1, tolc, max_hits, counter, hits, capacity);
    }
}

// eight 0/1 bytes -> one byte, lane k in bit k
inline uchar pack8(const uchar8 d)
{
#ifdef __ENDIAN_LITTLE__
    return (uchar)((as_ulong(d) * 0x0102040810204080UL) >> 56);   // byte k lands on bit 56 + k
#else
    return (uchar)(d.s0 | (d.s1 << 1) | (d.s2 << 2) | (d.s3 << 3) | (d.s4 << 4) | (d.s5 << 5) | (d.s6 << 6)
                   | (d.s7 << 7));
#endif
}

// Finder scan of CPU devices on the packed lines that threshold_cols_pack writes, rows then columns in one
// launch (bit p % 64 of word p / 64 of a line is its pixel p; bits past the line's end are garbage and
// masked): the run boundaries of 64 pixels come from one shift and xor and are visited lowest first; the
// same hits as finder_scan.
__kernel void scan_bits(__global const ulong *row_bits, __global const ulong *col_bits, const int width,
                        const int height, const int row_words, const int col_words,
                        const int tol1, const int tolc, const int max_hits,
                        __global int *counter, __global int4 *hits, const int capacity)
{
    const int gid = get_global_id(0);
    if (gid >= height + width) return;
    const int is_row = gid < height;
    const int words = is_row ? row_words : col_words;
    const int n = is_row ? width : height;          // the line's length
    const int id = gid;                              // line id: y for rows, height + x for columns
    __global const ulong *row = is_row ? row_bits + (size_t)gid * row_words
                                       : col_bits + (size_t)(gid - height) * col_words;
    int l0 = 0, l1 = 0, l2 = 0, l3 = 0, l4 = 0, nruns = 0, found = 0;
    ulong prev = row[0] & 1UL;          // "bit -1" = bit 0: no boundary at 0
    int cur = (int)prev;                // colour of the current run
    int run_start = 0;
    for (int k = 0; k <= words; ++k) {
        ulong t;
        int base;
        if (k < words) {
#ifdef __ENDIAN_LITTLE__
            const ulong x = row[k];
#else
            // rows are packed a byte at a time: byte k of memory holds bits 8k..8k+7 (columns: whole words)
            const ulong x = is_row ? as_ulong(as_uchar8(row[k]).s76543210) : row[k];
#endif
            t = x ^ ((x << 1) | prev);      // bit b: pixel 64 k + b differs from the one before
            prev = x >> 63;
            base = 64 * k;
            const int left = n - base;
            if (left < 64) t &= (1UL << left) - 1UL;
        } else {                            // the line's end: a boundary at n
            t = 1UL;
            base = n;
        }
        while (t != 0UL) {
            const int b = (int)popcount((t & (~t + 1UL)) - 1UL);   // the lowest set bit
            t &= t - 1UL;
            const int i = base + b;
            // the run [run_start, i) of colour cur has ended
            l0 = l1; l1 = l2; l2 = l3; l3 = l4; l4 = i - run_start;
            if (++nruns >= 5) {
                const int tt = finder_test(l0, l1, l2, l3, l4, tol1, tolc);
                if (tt && found < max_hits) {
                    emit_hit(counter, hits, capacity, id, 2 * (run_start - l3) - l2, tt, 1 - cur);
                    ++found;
                }
            }
            cur ^= 1;
            run_start = i;
        }
    }
}

#ifndef QR_CPU_VECS
#define QR_CPU_VECS 2      // int8 vectors per work-item of threshold_cols_pack: 8 * QR_CPU_VECS columns
                           // (4 or 8: 10-50 % slower, more partial cache-line writes per pass)
#endif
#define QR_NC (8 * QR_CPU_VECS)

__kernel void threshold_cols_pack(__global const uchar *grey, __global const ushort *rowsum,
                                  __global uchar *dark, __global uchar *row_bits, const int row_bytes,
                                  __global ulong *col_bits, const int col_words,
                                  const int width, const int height, const int radius, const int c)
{
    const int x0 = QR_NC * get_global_id(0);
    if (x0 >= width) return;
    if (x0 + QR_NC > width) {                  // the last, partial group of columns: threshold, then pack
        for (int x = x0; x < width; ++x) {
            threshold_column(grey, rowsum, dark, width, height, radius, c, x, 0, height);
            for (int j = 0; j < col_words; ++j) {
                ulong b = 0;
                for (int k = 0; k < 64 && 64 * j + k < height; ++k)
                    b |= (ulong)dark[(size_t)(64 * j + k) * width + x] << k;
                col_bits[(size_t)x * col_words + j] = b;
            }
        }
        for (int y = 0; y < height; ++y) {
            for (int x = x0; x < width; x += 8) {
                uint b = 0;
                for (int k = 0; k < 8 && x + k < width; ++k) b |= (uint)dark[(size_t)y * width + x + k] << k;
                row_bits[(size_t)y * row_bytes + (x >> 3)] = (uchar)b;
            }
        }
        return;
    }
    int8 cols[QR_CPU_VECS], sum[QR_CPU_VECS];
    // 64 rows of each column, bit y % 64 = row y; ulong4, not ulong8: with ulong8 (wider than AVX2)
    // PoCL 'built' a program without kernels
    ulong4 cb[2 * QR_CPU_VECS];
#pragma unroll
    for (int v = 0; v < QR_CPU_VECS; ++v) {
        const int8 xs = x0 + 8 * v + (int8)(0, 1, 2, 3, 4, 5, 6, 7);
        cols[v] = min(xs + radius, width - 1) - max(xs - radius, 0) + 1;
        sum[v] = 0;
        cb[2 * v] = cb[2 * v + 1] = (ulong4)0;
    }
    const int hi = min(radius, height - 1);
    for (int y = 0; y <= hi; ++y) {
#pragma unroll
        for (int v = 0; v < QR_CPU_VECS; ++v)
            sum[v] += convert_int8(vload8(0, rowsum + (size_t)y * width + x0 + 8 * v));
    }
    for (int y = 0; y < height; ++y) {
        const int rows = min(y + radius, height - 1) - max(y - radius, 0) + 1;
        const size_t i = (size_t)y * width + x0;
        const int add = y + radius + 1;
        const int sub = y - radius;
        const ulong4 shift = (ulong4)(ulong)(y & 63);
#pragma unroll
        for (int v = 0; v < QR_CPU_VECS; ++v) {
            const int8 g = convert_int8(vload8(0, grey + i + 8 * v));
            const uchar8 d = convert_uchar8(-((g + c) * (rows * cols[v]) < sum[v]));
            vstore8(d, 0, dark + i + 8 * v);
            row_bits[(size_t)y * row_bytes + (x0 >> 3) + v] = pack8(d);
            cb[2 * v] |= convert_ulong4(d.lo) << shift;
            cb[2 * v + 1] |= convert_ulong4(d.hi) << shift;
            if (add < height) sum[v] += convert_int8(vload8(0, rowsum + (size_t)add * width + x0 + 8 * v));
            if (sub >= 0) sum[v] -= convert_int8(vload8(0, rowsum + (size_t)sub * width + x0 + 8 * v));
        }
        if ((y & 63) == 63 || y == height - 1) {
#pragma unroll
            for (int v = 0; v < 2 * QR_CPU_VECS; ++v) {
                ulong w4[4];
                vstore4(cb[v], 0, w4);
                for (int k = 0; k < 4; ++k) col_bits[(size_t)(x0 + 4 * v + k) * col_words + (y >> 6)] = w4[k];
                cb[v] = (ulong4)0;
            }
        }
    }
}
