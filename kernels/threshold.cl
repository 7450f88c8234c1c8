// Local adaptive threshold (stage 1): dark = grey < mean(window) - C, window clamped at the border.
// Two passes of running sums, so the cost per pixel does not grow with the window:
//   box_rows:  one work-item per row, horizontal window sums into rowsum
//   threshold_cols: one work-item per column, vertical sums of rowsum, then the integer test
//   (grey + C) * area < sum, the same as src/qrreader/threshold.py.

__kernel void box_rows(__global const uchar *grey, __global int *rowsum,
                       const int width, const int height, const int radius)
{
    const int y = get_global_id(0);
    if (y >= height) return;
    __global const uchar *g = grey + (size_t)y * width;
    __global int *out = rowsum + (size_t)y * width;
    int sum = 0;
    const int first = min(radius, width - 1);
    for (int x = 0; x <= first; ++x) sum += g[x];
    for (int x = 0; x < width; ++x) {
        out[x] = sum;
        const int add = x + radius + 1;
        const int sub = x - radius;
        if (add < width) sum += g[add];
        if (sub >= 0) sum -= g[sub];
    }
}

__kernel void threshold_cols(__global const uchar *grey, __global const int *rowsum,
                             __global uchar *dark, const int width, const int height,
                             const int radius, const int c)
{
    const int x = get_global_id(0);
    if (x >= width) return;
    const int cols = min(x + radius, width - 1) - max(x - radius, 0) + 1;
    int sum = 0;
    const int first = min(radius, height - 1);
    for (int y = 0; y <= first; ++y) sum += rowsum[(size_t)y * width + x];
    for (int y = 0; y < height; ++y) {
        const int rows = min(y + radius, height - 1) - max(y - radius, 0) + 1;
        const size_t i = (size_t)y * width + x;
        dark[i] = ((int)grey[i] + c) * (rows * cols) < sum ? 1 : 0;
        const int add = y + radius + 1;
        const int sub = y - radius;
        if (add < height) sum += rowsum[(size_t)add * width + x];
        if (sub >= 0) sum -= rowsum[(size_t)sub * width + x];
    }
}
