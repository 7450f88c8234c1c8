// Local adaptive threshold (stage 1): dark = grey < mean(window) - C, window clamped at the border.
// Two passes of running sums, so the cost per pixel does not grow with the window:
//   box_rows:        horizontal window sums into rowsum (ushort: at most 255 * 255 = 65025)
//   threshold_cols*: vertical sums of rowsum, then the integer test (grey + C) * area < sum, the same as
//                    src/qrreader/threshold.py.
// Each line can be cut into segments of seglen pixels, one work-item per segment (GPUs want many work-items;
// a segment starts with the window sum at its first pixel). seglen >= the line length: one work-item per line.
// threshold_cols_vec (CPU devices) does 8 adjacent columns per work-item with int8 vectors and also writes
// the transposed image (column-major) so that the column finder scan reads contiguous memory.

__kernel void box_rows(__global const uchar *grey, __global ushort *rowsum,
                       const int width, const int height, const int radius, const int seglen,
                       __global int *hit_counter)
{
    const int gid = get_global_id(0);
    const int nseg = (width + seglen - 1) / seglen;
    if (gid == 0) hit_counter[0] = 0;          // reset for this frame's finder scan (in-order queue)
    if (gid >= height * nseg) return;
    const int y = gid % height;                // adjacent work-items: adjacent rows of one segment
    const int x0 = (gid / height) * seglen;
    const int x1 = min(x0 + seglen, width);
    __global const uchar *g = grey + (size_t)y * width;
    __global ushort *out = rowsum + (size_t)y * width;
    int sum = 0;
    const int lo = max(x0 - radius, 0), hi = min(x0 + radius, width - 1);
    for (int x = lo; x <= hi; ++x) sum += g[x];
    for (int x = x0; x < x1; ++x) {
        out[x] = (ushort)sum;
        const int add = x + radius + 1;
        const int sub = x - radius;
        if (add < width) sum += g[add];
        if (sub >= 0) sum -= g[sub];
    }
}

// one column x, rows [y0, y1); writes dark, and darkT (column-major) when darkT is not null
inline void threshold_column(__global const uchar *grey, __global const ushort *rowsum, __global uchar *dark,
                             __global uchar *darkT, const int width, const int height, const int radius,
                             const int c, const int x, const int y0, const int y1)
{
    const int cols = min(x + radius, width - 1) - max(x - radius, 0) + 1;
    int sum = 0;
    const int lo = max(y0 - radius, 0), hi = min(y0 + radius, height - 1);
    for (int y = lo; y <= hi; ++y) sum += rowsum[(size_t)y * width + x];
    for (int y = y0; y < y1; ++y) {
        const int rows = min(y + radius, height - 1) - max(y - radius, 0) + 1;
        const size_t i = (size_t)y * width + x;
        const uchar d = ((int)grey[i] + c) * (rows * cols) < sum ? 1 : 0;
        dark[i] = d;
        if (darkT) darkT[(size_t)x * height + y] = d;
        const int add = y + radius + 1;
        const int sub = y - radius;
        if (add < height) sum += rowsum[(size_t)add * width + x];
        if (sub >= 0) sum -= rowsum[(size_t)sub * width + x];
    }
}

__kernel void threshold_cols(__global const uchar *grey, __global const ushort *rowsum,
                             __global uchar *dark, const int width, const int height,
                             const int radius, const int c, const int seglen)
{
    const int gid = get_global_id(0);
    const int nseg = (height + seglen - 1) / seglen;
    if (gid >= width * nseg) return;
    const int x = gid % width;                 // adjacent work-items: adjacent columns (coalesced)
    const int y0 = (gid / width) * seglen;
    threshold_column(grey, rowsum, dark, 0, width, height, radius, c, x, y0, min(y0 + seglen, height));
}

__kernel void threshold_cols_vec(__global const uchar *grey, __global const ushort *rowsum,
                                 __global uchar *dark, __global uchar *darkT, const int width,
                                 const int height, const int radius, const int c)
{
    const int x0 = 8 * get_global_id(0);
    if (x0 >= width) return;
    if (x0 + 8 > width) {                      // the last, partial group of columns
        for (int x = x0; x < width; ++x)
            threshold_column(grey, rowsum, dark, darkT, width, height, radius, c, x, 0, height);
        return;
    }
    const int8 xs = x0 + (int8)(0, 1, 2, 3, 4, 5, 6, 7);
    const int8 cols = min(xs + radius, width - 1) - max(xs - radius, 0) + 1;
    int8 sum = 0;
    const int hi = min(radius, height - 1);
    for (int y = 0; y <= hi; ++y) sum += convert_int8(vload8(0, rowsum + (size_t)y * width + x0));
    __global uchar *t = darkT + (size_t)x0 * height;
    for (int y = 0; y < height; ++y) {
        const int rows = min(y + radius, height - 1) - max(y - radius, 0) + 1;
        const size_t i = (size_t)y * width + x0;
        const int8 g = convert_int8(vload8(0, grey + i));
        const uchar8 d = convert_uchar8(-((g + c) * (rows * cols) < sum));
        vstore8(d, 0, dark + i);
        t[y] = d.s0; t[height + y] = d.s1; t[2 * height + y] = d.s2; t[3 * height + y] = d.s3;
        t[4 * height + y] = d.s4; t[5 * height + y] = d.s5; t[6 * height + y] = d.s6; t[7 * height + y] = d.s7;
        const int add = y + radius + 1;
        const int sub = y - radius;
        if (add < height) sum += convert_int8(vload8(0, rowsum + (size_t)add * width + x0));
        if (sub >= 0) sum -= convert_int8(vload8(0, rowsum + (size_t)sub * width + x0));
    }
}
