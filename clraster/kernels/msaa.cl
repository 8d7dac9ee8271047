/* Multisampling (frame/msaa.py): a visibility plane per sample, plane s of every buffer
 * at s * plane_stride; sample s of a pixel sits at its centre plus the s-th standard
 * offset (modes.SAMPLE_POSITIONS). A pixel's colour is shaded once for each triangle
 * covering any of its samples, at the first of them (in the standard order): never
 * outside the triangle, as centroid sampling. */

/* SAMPLES, the samples a pixel, is a build option: the loops over them unroll and a
 * pixel's ids stay in registers (frame/msaa.py always sets it; the default lets the
 * file build alone, as tests/test_modes.py builds every kernel file). */
#ifndef SAMPLES
#define SAMPLES 4
#endif

/* Which samples are shaded: shade_ids[(s - 1) stride + p] is plane s's triangle where
 * no earlier sample of the pixel sees it, else -1 (not shaded). Plane 0 is always shaded
 * where covered: its ids are the raster's own. edge[p]: whether the pixel's samples
 * see more than one triangle (or one and nothing); most see one, in every sample. */
__kernel void msaa_shade_ids(__global const int *ids, const int plane_stride,
                             const int n_pixels, const int vector_width, const int n_vectors,
                             __global int *shade_ids, __global uchar *edge,
                             __global uchar *vector_flags)
{
    const int p = get_global_id(0);
    if (p >= n_pixels)
        return;
    const int t0 = ids[p];
    bool uniform = true;
    for (int s = 1; s < SAMPLES; ++s)
        uniform = uniform && ids[s * plane_stride + p] == t0;
    edge[p] = !uniform;
    if (uniform) {
        for (int s = 1; s < SAMPLES; ++s)
            shade_ids[(s - 1) * plane_stride + p] = -1;
        return;
    }
    for (int s = 1; s < SAMPLES; ++s) {
        const int t = ids[s * plane_stride + p];
        bool first = t >= 0;
        for (int r = 0; r < s; ++r)
            first = first && ids[r * plane_stride + p] != t;
        shade_ids[(s - 1) * plane_stride + p] = first ? t : -1;
        if (first)  /* plane s shades the vector of pixels holding p (a benign race) */
            vector_flags[(s - 1) * n_vectors + p / vector_width] = 1;
    }
}

/* Each later plane's list of the vectors of pixels it shades (in any order):
 * lists[(s - 1) list_stride + k], counts[s - 1] of them. */
__kernel void msaa_vector_lists(__global const uchar *vector_flags, const int n_vectors,
                                const int list_stride, volatile __global int *counts,
                                __global int *lists)
{
    const int v = get_global_id(0), s = get_global_id(1);
    if (v >= n_vectors || !vector_flags[s * n_vectors + v])
        return;
    lists[s * list_stride + atomic_inc(&counts[s])] = v;
}

/* The colour of each edge pixel, in place in `color` (plane 0's shaded colour, which
 * is already the answer where every sample sees one triangle): each shaded sample's
 * colour (planes 1.. in `colors`, written at their shaded samples only) and the first
 * empty sample's background, times the
 * share of the pixel's samples that see that triangle (or nothing). */
__kernel void msaa_resolve(__global const int *ids, __global const uchar *edge,
                           __global const float4 *colors, const int plane_stride,
                           const int n_pixels, const float4 background,
                           __global float4 *color)
{
    const int p = get_global_id(0);
    if (p >= n_pixels || !edge[p])
        return;
    float4 sum = (float4)(0.0f);
    for (int s = 0; s < SAMPLES; ++s) {
        const int t = ids[s * plane_stride + p];
        bool first = true;
        int count = 0;
        for (int r = 0; r < SAMPLES; ++r) {
            const int other = ids[r * plane_stride + p];
            first = first && (r >= s || other != t);
            count += other == t;
        }
        if (first)
            sum += (float)count * (s == 0 ? color[p] : t < 0 ? background
                                   : colors[(s - 1) * plane_stride + p]);
    }
    color[p] = sum * (1.0f / (float)SAMPLES);
}
