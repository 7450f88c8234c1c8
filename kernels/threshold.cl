// Local adaptive threshold (stage 1): dark = grey < mean(window) - C, window clamped at the border.
// Two passes of running sums, so the cost per pixel does not grow with the window:
//   box_rows:        horizontal window sums into rowsum (ushort: at most 255 * 255 = 65025)
//   threshold_cols*: vertical sums of rowsum, then the integer test (grey + C) * area < sum, the same as
//                    src/qrreader/threshold.py.
// Each line can be cut into segments of seglen pixels, one work-item per segment (GPUs want many work-items;
// a segment starts with the window sum at its first pixel). seglen >= the line length: one work-item per line.
// CPU devices use threshold_cols_pack (kernels/finder_scan.cl) instead of threshold_cols: 16 columns per
// work-item with int8 vectors, writing the packed lines that its scan_bits scans.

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

// one column x, rows [y0, y1)
inline void threshold_column(__global const uchar *grey, __global const ushort *rowsum, __global uchar *dark,
                             const int width, const int height, const int radius,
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
    threshold_column(grey, rowsum, dark, width, height, radius, c, x, y0, min(y0 + seglen, height));
}
