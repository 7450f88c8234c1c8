// Finder-pattern line scan (stage 2): one work-item per line, rows and columns in one launch
// (work-items 0..height-1 scan rows, height..height+width-1 scan columns).
// Runs are measured on the fly; whenever a run ends the last five runs are tested for 1:1:3:1:1
// in integers (see src/qrreader/scan.py, the NumPy reference that computes the same hits).
// Both polarities in one pass: pol = 0 when the window starts dark, 1 when it starts light.
// Each line writes up to max_hits hits into its own slots, in scan order, and its count.

__kernel void finder_scan(__global const uchar *dark, const int width, const int height,
                          const int tol1, const int tolc, const int max_hits,
                          __global int *counts, __global int *pos2, __global int *widths,
                          __global uchar *pols)
{
    const int gid = get_global_id(0);
    if (gid >= height + width) return;
    const int is_row = gid < height;
    const int line = is_row ? gid : gid - height;
    const int n = is_row ? width : height;
    const size_t base = is_row ? (size_t)line * width : (size_t)line;
    const size_t step = is_row ? 1 : (size_t)width;
    const size_t slot0 = (size_t)gid * max_hits;

    int len[5] = {0, 0, 0, 0, 0};     // last five run lengths, len[4] the newest
    int st[5] = {0, 0, 0, 0, 0};      // their start positions
    int col0[5] = {0, 0, 0, 0, 0};    // their colours
    int nruns = 0, found = 0;
    uchar cur = dark[base];
    int run_start = 0;
    for (int i = 1; i <= n; ++i) {
        const uchar v = (i < n) ? dark[base + (size_t)i * step] : (uchar)(cur ^ 1);
        if (v == cur) continue;
        // the run [run_start, i) of colour cur has ended
        for (int k = 0; k < 4; ++k) { len[k] = len[k + 1]; st[k] = st[k + 1]; col0[k] = col0[k + 1]; }
        len[4] = i - run_start; st[4] = run_start; col0[4] = cur;
        ++nruns;
        if (nruns >= 5) {
            const int t = len[0] + len[1] + len[2] + len[3] + len[4];
            const int ok = t >= 7
                && abs(70 * len[0] - 10 * t) <= tol1 * t
                && abs(70 * len[1] - 10 * t) <= tol1 * t
                && abs(70 * len[3] - 10 * t) <= tol1 * t
                && abs(70 * len[4] - 10 * t) <= tol1 * t
                && abs(70 * len[2] - 30 * t) <= tolc * t;
            if (ok && found < max_hits) {
                pos2[slot0 + found] = 2 * st[2] + len[2];
                widths[slot0 + found] = t;
                pols[slot0 + found] = (uchar)(1 - col0[0]);
                ++found;
            }
        }
        cur = v;
        run_start = i;
    }
    counts[gid] = found;
}
