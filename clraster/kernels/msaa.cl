/* Multisampling (frame/msaa.py): a visibility plane per sample, plane s of every buffer
 * at s * plane_stride; sample s of a pixel sits at its centre plus the s-th standard
 * offset (modes.SAMPLE_POSITIONS). A pixel's colour is shaded once for each triangle
 * covering any of its samples, by the plane of the first of them (in the standard
 * order), at the centroid of them (shade_lanes.h's move_to_centroid). */

/* SAMPLES, the samples a pixel, is a build option: the loops over them unroll and a
 * pixel's ids stay in registers (frame/msaa.py always sets it; the default lets the
 * file build alone, as tests/test_modes.py builds every kernel file). */
#include "inline_ops.h"
#ifndef SAMPLES
#define SAMPLES 4
#endif

/* The pixels a work-item of both kernels takes, consecutive: 16 (frame/msaa.py's
 * MSAA_RUN), as run_is_uniform's vectors. */
#define RUN 16

/* A run's ids of one sample as a vector (int16: RUN is 16), an aligned load: runs start
 * at multiples of 16 pixels and planes at multiples of 16 (frame/msaa.py's stride),
 * and PoCL's vector load builtin is a call. Lanes past the frame's last pixel read the
 * plane's padding; they are masked. */
#define RUN_OF(ids, at) (*(__global const int16 *)((ids) + (at)))
#define RUN_IDS(t, ids, plane_stride, p0) \
    int16 t[SAMPLES]; \
    for (int s = 0; s < SAMPLES; ++s) \
        t[s] = RUN_OF(ids, s * plane_stride + p0);

/* A lane mask's bits, lane k as bit k (a macro: functions taking or returning 16-wide
 * vectors change the ABI without AVX-512, and the compiler warns). */
#define LANE_BIT16 (int16)(1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192, \
                           16384, 32768)
#define OR_LANES8(v) ((v).s0 | (v).s1 | (v).s2 | (v).s3 | (v).s4 | (v).s5 | (v).s6 | (v).s7)
#define LANE_BITS(mask) ((uint)OR_LANES8(((mask) & LANE_BIT16).lo | ((mask) & LANE_BIT16).hi))

/* The pixels of the run from p0 whose samples see more than one triangle (or one and
 * nothing), as bits; straight from memory (an array of the run's ids would live
 * there). */
INLINE uint edge_bits(__global const int *ids, const int plane_stride, const int p0,
                      const int n_pixels)
{
    const int16 lanes = (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    const int16 t0 = RUN_OF(ids, p0);
    int16 differ = (int16)(0);
    for (int s = 1; s < SAMPLES; ++s)
        differ |= RUN_OF(ids, s * plane_stride + p0) != t0;
    differ &= p0 + lanes < n_pixels;
    return LANE_BITS(differ);
}

/* Which samples are shaded, as lists: the pixels whose sample s (s >= 1) is the first
 * of the pixel's samples to see its triangle go into plane s's list,
 * pixel_lists[(s - 1) plane_stride + k], counts[s - 1] of them; plane 0 is shaded
 * everywhere, its ids are the raster's own. The runs of RUN pixels that hold a pixel
 * whose samples see more than one triangle (or one and nothing: an edge pixel) go into
 * edge_runs, counts[SAMPLES - 1] of them (most pixels see one triangle in every
 * sample: their run is tested in a few vector operations). A work-item takes a run; a
 * work-group counts its runs' entries in local memory and reserves each list's slots
 * with one global atomic (one a run had cost a third of the kernel, the two cores
 * contending for the counters). Lists come out in pixel order within a run. */
__kernel void msaa_classify(__global const int *ids, const int plane_stride,
                            const int n_pixels, volatile __global int *counts, __global int *pixel_lists,
                            __global int *edge_runs)
{
    /* [s - 1]: plane s's entries; [SAMPLES - 1]: the edge runs */
    volatile __local int group_count[SAMPLES];
    __local int group_base[SAMPLES];
    const int lid = get_local_id(0), lsize = get_local_size(0);
    for (int b = lid; b < SAMPLES; b += lsize)
        group_count[b] = 0;
    barrier(CLK_LOCAL_MEM_FENCE);
    /* The barriers are unconditional (as setup.cl's): a run past the frame is empty. */
    const int run = get_global_id(0), p0 = run * RUN;
    uint shaded[SAMPLES];  /* [s]: plane s's lanes; [0]: the run's edge lanes */
    int slot[SAMPLES];
    for (int s = 0; s < SAMPLES; ++s)
        shaded[s] = 0;
    const uint edge = p0 < n_pixels ? edge_bits(ids, plane_stride, p0, n_pixels) : 0;
    if (edge) {
        RUN_IDS(t, ids, plane_stride, p0)
        shaded[0] = 1;
        slot[0] = ATOMIC_INC(&group_count[SAMPLES - 1]);
        const int16 edge_lane = ((int16)(edge) & LANE_BIT16) != 0;
        for (int s = 1; s < SAMPLES; ++s) {
            int16 first = edge_lane & (t[s] >= 0);
            for (int r = 0; r < s; ++r)
                first &= t[r] != t[s];
            shaded[s] = LANE_BITS(first);
            if (shaded[s])
                slot[s] = ATOMIC_ADD(&group_count[s - 1], (int)popcount(shaded[s]));
        }
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    for (int b = lid; b < SAMPLES; b += lsize)
        if (group_count[b])
            group_base[b] = ATOMIC_ADD(&counts[b], group_count[b]);
    barrier(CLK_LOCAL_MEM_FENCE);
    if (shaded[0])
        edge_runs[group_base[SAMPLES - 1] + slot[0]] = run;
    for (int s = 1; s < SAMPLES; ++s) {
        if (!shaded[s])
            continue;
        __global int *list = pixel_lists + (s - 1) * plane_stride + group_base[s - 1]
                             + slot[s];
        for (int k = 0; k < RUN; ++k)
            if (shaded[s] & (1u << k))
                *list++ = p0 + k;
    }
}

/* The colour of each edge pixel of the listed runs, in place in `color` (plane 0's
 * shaded colour, which is already the answer where every sample sees one triangle):
 * each shaded sample's colour (planes 1.. in `colors`, written at their shaded samples
 * only) and the first empty sample's background, times the share of the pixel's
 * samples that see that triangle (or nothing). */
__kernel void msaa_resolve(__global const int *ids, __global const int *edge_runs,
                           const int n_runs, __global const float4 *colors,
                           const int plane_stride, const int n_pixels,
                           const float4 background, __global float4 *color)
{
    if (get_global_id(0) >= n_runs)
        return;
    const int p0 = edge_runs[get_global_id(0)] * RUN;
    const uint edge = edge_bits(ids, plane_stride, p0, n_pixels);
    for (int k = 0; k < RUN; ++k) {
        if (!(edge & (1u << k)))
            continue;
        const int p = p0 + k;
        int id[SAMPLES];
        for (int s = 0; s < SAMPLES; ++s)
            id[s] = ids[s * plane_stride + p];
        float4 sum = (float4)(0.0f);
        for (int s = 0; s < SAMPLES; ++s) {
            bool first = true;
            int count = 0;
            for (int r = 0; r < SAMPLES; ++r) {
                first = first && (r >= s || id[r] != id[s]);
                count += id[r] == id[s];
            }
            if (first)
                sum += (float)count * (s == 0 ? color[p] : id[s] < 0 ? background
                                       : colors[(s - 1) * plane_stride + p]);
        }
        color[p] = sum * (1.0f / (float)SAMPLES);
    }
}
