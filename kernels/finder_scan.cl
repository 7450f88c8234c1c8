// Finder-pattern line scan (stage 2): rows and columns in one launch. Runs are measured on the fly; whenever
// a run ends the last five runs are tested for 1:1:3:1:1 in integers (see src/qrreader/scan.py, the NumPy
// reference that computes the same hits). Both polarities in one pass: pol = 0 when the window starts dark,
// 1 when it starts light.
//
// Work-items: rows first (h * nseg_r of them), then columns (w * nseg_c). A line can be cut into segments of
// seg pixels (GPUs); the work-item of segment [a, b) reports the hits whose fifth run ends at a boundary in
// (a, b] (b = n: the line's end). It starts at the fifth run boundary at or before a (found by walking back),
// so that it knows the five runs before its first boundary, exactly as a scan from the line's start would.
// One segment per line (seg >= n) is the plain sequential scan (CPUs).
// Columns are read from cols_src at x * cols_line + y * cols_step (the image itself: line 1, step width);
// contiguous lines (rows) skip equal pixels eight at a time.
// threshold_cols_scan (CPU devices) fuses the column threshold with the column scan: 8 columns per
// int8 vector, walking down the rows; a pixel that differs from the one above ends a run of
// its column (one 64-bit test per row finds them), so the columns are never read again. It also writes the
// dark image packed 8 px a byte, which row_scan_bits then scans 64 px a word.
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

// Row scan of CPU devices on the packed rows that threshold_cols_scan writes (bit x % 64 of word x / 64 of a
// row is pixel x; bits past the width are garbage and masked): the run boundaries of 64 pixels come from one
// shift and xor, and are visited lowest first; the same hits as finder_scan's row scan.
__kernel void row_scan_bits(__global const ulong *bits, const int width, const int height, const int words,
                            const int tol1, const int tolc, const int max_hits,
                            __global int *counter, __global int4 *hits, const int capacity)
{
    const int y = get_global_id(0);
    if (y >= height) return;
    __global const ulong *row = bits + (size_t)y * words;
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
            const ulong x = as_ulong(as_uchar8(row[k]).s76543210);   // byte k of memory: bits 8k..8k+7
#endif
            t = x ^ ((x << 1) | prev);      // bit b: pixel 64 k + b differs from the one before
            prev = x >> 63;
            base = 64 * k;
            const int n = width - base;
            if (n < 64) t &= (1UL << n) - 1UL;
        } else {                            // the line's end: a boundary at width
            t = 1UL;
            base = width;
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
                    emit_hit(counter, hits, capacity, y, 2 * (run_start - l3) - l2, tt, 1 - cur);
                    ++found;
                }
            }
            cur ^= 1;
            run_start = i;
        }
    }
}

#ifndef QR_CPU_VECS
#define QR_CPU_VECS 2      // int8 vectors per work-item of threshold_cols_scan: 8 * QR_CPU_VECS columns
#endif
#define QR_NC (8 * QR_CPU_VECS)

__kernel void threshold_cols_scan(__global const uchar *grey, __global const ushort *rowsum,
                                  __global uchar *dark, __global uchar *bits, const int row_bytes,
                                  const int width, const int height,
                                  const int radius, const int c, const int tol1, const int tolc,
                                  const int max_hits, __global int *counter, __global int4 *hits,
                                  const int capacity)
{
    const int x0 = QR_NC * get_global_id(0);
    if (x0 >= width) return;
    if (x0 + QR_NC > width) {                  // the last, partial group of columns: threshold, then scan
        for (int x = x0; x < width; ++x) {
            threshold_column(grey, rowsum, dark, width, height, radius, c, x, 0, height);
            scan_segment(dark + x, width, height, 0, height, height + x, tol1, tolc, max_hits, counter, hits,
                         capacity);
        }
        for (int y = 0; y < height; ++y) {     // and its bytes of the packed rows
            for (int x = x0; x < width; x += 8) {
                uint b = 0;
                for (int k = 0; k < 8 && x + k < width; ++k) b |= (uint)dark[(size_t)y * width + x + k] << k;
                bits[(size_t)y * row_bytes + (x >> 3)] = (uchar)b;
            }
        }
        return;
    }
    int8 cols[QR_CPU_VECS], sum[QR_CPU_VECS];
    uchar8 prev[QR_CPU_VECS], d[QR_CPU_VECS];
#pragma unroll
    for (int v = 0; v < QR_CPU_VECS; ++v) {
        const int8 xs = x0 + 8 * v + (int8)(0, 1, 2, 3, 4, 5, 6, 7);
        cols[v] = min(xs + radius, width - 1) - max(xs - radius, 0) + 1;
        sum[v] = 0;
        prev[v] = (uchar8)0;
    }
    const int hi = min(radius, height - 1);
    for (int y = 0; y <= hi; ++y) {
#pragma unroll
        for (int v = 0; v < QR_CPU_VECS; ++v)
            sum[v] += convert_int8(vload8(0, rowsum + (size_t)y * width + x0 + 8 * v));
    }
    // run state per column: the last four run lengths, the current run's start, runs so far, hits so far
    int L1[QR_NC], L2[QR_NC], L3[QR_NC], L4[QR_NC], start[QR_NC], nruns[QR_NC], found[QR_NC];
    for (int k = 0; k < QR_NC; ++k) {
        L1[k] = L2[k] = L3[k] = L4[k] = 0;
        start[k] = 0; nruns[k] = 0; found[k] = 0;
    }
    for (int y = 0; y <= height; ++y) {
        if (y < height) {
            const int rows = min(y + radius, height - 1) - max(y - radius, 0) + 1;
            const size_t i = (size_t)y * width + x0;
            const int add = y + radius + 1;
            const int sub = y - radius;
#pragma unroll
            for (int v = 0; v < QR_CPU_VECS; ++v) {
                const int8 g = convert_int8(vload8(0, grey + i + 8 * v));
                d[v] = convert_uchar8(-((g + c) * (rows * cols[v]) < sum[v]));
                vstore8(d[v], 0, dark + i + 8 * v);
                bits[(size_t)y * row_bytes + (x0 >> 3) + v] = pack8(d[v]);
                if (add < height) sum[v] += convert_int8(vload8(0, rowsum + (size_t)add * width + x0 + 8 * v));
                if (sub >= 0) sum[v] -= convert_int8(vload8(0, rowsum + (size_t)sub * width + x0 + 8 * v));
            }
            if (y == 0) {
#pragma unroll
                for (int v = 0; v < QR_CPU_VECS; ++v) prev[v] = d[v];
                continue;
            }
        } else {
#pragma unroll
            for (int v = 0; v < QR_CPU_VECS; ++v) d[v] = prev[v] ^ (uchar8)1;   // the end of every column
        }
#pragma unroll
        for (int v = 0; v < QR_CPU_VECS; ++v) {
            // lanes whose pixel differs from the one above: one bit (bit 0 of the lane's byte) each
#ifdef __ENDIAN_LITTLE__
            ulong x = as_ulong(d[v] ^ prev[v]);
            const ulong dv = as_ulong(d[v]);
            while (x != 0) {
                const int bit = (int)popcount((x & (~x + 1UL)) - 1UL);     // lowest set bit = lowest lane
                const int k = 8 * v + (bit >> 3);
                x &= x - 1UL;
                const int pol = (int)((dv >> bit) & 1UL);
#else
            uchar ch[8], dc[8];
            vstore8(d[v] ^ prev[v], 0, ch);
            vstore8(d[v], 0, dc);
            for (int kk = 0; kk < 8; ++kk) {
                if (!ch[kk]) continue;
                const int k = 8 * v + kk;
                const int pol = dc[kk];
#endif
                // the run [start, y) of column x0 + k has ended; it had the old colour 1 - d, and so has the
                // oldest of the five: pol = d
                const int l4 = y - start[k];
                const int l0 = L1[k], l1 = L2[k], l2 = L3[k], l3 = L4[k];
                L1[k] = l1; L2[k] = l2; L3[k] = l3; L4[k] = l4;
                if (++nruns[k] >= 5) {
                    const int t = finder_test(l0, l1, l2, l3, l4, tol1, tolc);
                    if (t && found[k] < max_hits) {
                        emit_hit(counter, hits, capacity, height + x0 + k, 2 * (start[k] - l3) - l2, t, pol);
                        ++found[k];
                    }
                }
                start[k] = y;
            }
            prev[v] = d[v];
        }
    }
}
