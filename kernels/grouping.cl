// Grouping (stage 4) in dense scenes: for each predicted third-pattern position, the nearest finder pattern
// other than the pair that predicted it (the smallest index on ties), and its squared distance in float32 as
// src/qrreader/thirds.py's nearest_thirds (the NumPy reference) computes it: (px - x)^2 + (py - y)^2,
// each operation rounded on its own (no fused multiply-add), so that both backends give the same triples.
// A work-item takes 8 predictions, one a vector lane (the arrays padded to a multiple of 8), and walks the
// patterns in order, so each lane keeps the first of its nearest. (Lanes as predictions: ~3x faster than a
// scalar loop on PoCL, the 2-core dev VM, for a 60-code sheet's 70,000 predictions x 187 patterns.)
__kernel void nearest_thirds(__global const float *pts, const int n, __global const float *pred_x,
                             __global const float *pred_y, __global const int *ex_a, __global const int *ex_b,
                             const int m8, __global float *best_out, __global int *idx_out)
{
#pragma OPENCL FP_CONTRACT OFF
    const int i = get_global_id(0);
    if (8 * i >= m8)
        return;
    const float8 qx = vload8(i, pred_x), qy = vload8(i, pred_y);
    const int8 a = vload8(i, ex_a), b = vload8(i, ex_b);
    float8 best = (float8)(INFINITY);
    int8 c = (int8)(n);
    for (int j = 0; j < n; ++j) {
        const float8 dx = qx - (float8)(pts[2 * j]);
        const float8 dy = qy - (float8)(pts[2 * j + 1]);
        const float8 sx = dx * dx;
        const float8 sy = dy * dy;
        const int8 jj = (int8)(j);
        const float8 d2 = select(sx + sy, (float8)(INFINITY), (jj == a) | (jj == b));
        const int8 better = isless(d2, best);
        best = select(best, d2, better);
        c = select(c, jj, better);
    }
    vstore8(best, i, best_out);
    vstore8(c, i, idx_out);
}
