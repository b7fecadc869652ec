"""The renderer's per-ray loops, compiled with numba: world rays from camera rays, and shading.

One pass over the rays does what a chain of numpy calls would do in a dozen (a gather, an
arithmetic step and a temporary array each): every ray's face tables, light, texel and colour
are read and written once. The loops release the GIL (`nogil`), so the renderer's two shading
threads (plugins.render.prepared.in_chunks) run them in parallel on disjoint ray ranges; they
are compiled on first use and the machine code is kept in __pycache__ (`cache`).

Float32 throughout, as the numpy formulation it replaces: constants are typed so no step is
promoted to float64.
"""

from __future__ import annotations

import numba
import numpy as np

_ONE = np.float32(1.0)
_ZERO = np.float32(0.0)
_EPS = np.float32(1e-8)
_TO_BYTE = np.float32(255.0)

# error_model="numpy": a division by zero gives inf instead of a Python exception (no check per
# division). The fast-math flags let LLVM reorder and contract float arithmetic and use
# reciprocals (half the kernel's time); "nnan" / "ninf" stay off, since a miss is a t of inf
_compiled = numba.njit(nogil=True, cache=True, error_model="numpy",
                       fastmath={"nsz", "arcp", "contract", "afn", "reassoc"})


@_compiled
def world_rays(rays_cam, R, origin, unit_z, out, a, b):
    """out[i] = (origin, R @ rays_cam[:, i]) for i in [a, b). `unit_z`: every ray's z is 1."""
    for i in range(a, b):
        x, y = rays_cam[0, i], rays_cam[1, i]
        z = _ONE if unit_z else rays_cam[2, i]
        for j in range(3):
            out[i, j] = origin[j]
            out[i, 3 + j] = R[j, 0] * x + R[j, 1] * y + R[j, 2] * z


@_compiled
def shade(a, b, t, prim, normals_in, uvs, rays_cam,
          sign, base, face_semantic, face_space, face_textured, chart, texture, atlas,
          numer, q, group, colors, inv_r2, lit_mask, use_mask,
          faces, vertex_colors, vertex_color_lighting, grey, background, miss_face,
          out_hit, out_image, out_normals, out_semantic, out_space):
    """Shade rays [a, b) of a cast (see PreparedScene.shade_into for what each term is).

    t: hit distances (misses become 0 here); prim / normals_in / uvs: the cast's primitive ids,
    normals and barycentrics; rays_cam: 3 x N camera-frame directions. Per face (M + 1 rows, the
    last one a miss's): sign, base (3 x), labels, textured flag, chart (6 x), texture (4 x).
    Point lights: numer (L x M + 1), q (L x 3, camera frame), group (L), colors (G x 3),
    lit_mask (L x N, read when use_mask: False where a shadow ray was blocked)."""
    n_lights = numer.shape[0]
    has_vc = vertex_colors.shape[0] > 0
    in_place = out_normals.ctypes.data == normals_in.ctypes.data
    for i in range(a, b):
        ti = t[i]
        hit = np.isfinite(ti)
        out_hit[i] = hit
        if hit:
            f = prim[i]
        else:
            ti = _ZERO
            t[i] = _ZERO
            f = miss_face
        s = sign[f]
        # the normal facing the viewer; when it already does and out_normals is the cast's own
        # buffer, nothing to read or write (most rays: a third of the loop's memory traffic)
        if s != _ONE or not in_place:
            for j in range(3):
                out_normals[i, j] = normals_in[i, j] * s
        out_semantic[i] = face_semantic[f]
        out_space[i] = face_space[f]
        if not hit:
            for j in range(3):
                out_image[i, j] = background[j]
            continue

        l0, l1, l2 = base[0, f], base[1, f], base[2, f]
        if n_lights:
            px, py, pz = rays_cam[0, i] * ti, rays_cam[1, i] * ti, rays_cam[2, i] * ti
            for k in range(n_lights):
                if use_mask and not lit_mask[k, i]:
                    continue
                x, y, z = px + q[k, 0], py + q[k, 1], pz + q[k, 2]
                d2 = x * x + y * y + z * z
                # numer / ((1 + d^2 / r^2) d), d the distance from the hit to the light
                contrib = numer[k, f] / ((d2 * inv_r2 + _ONE) * np.sqrt(d2 + _EPS))
                g = group[k]
                l0 += colors[g, 0] * contrib
                l1 += colors[g, 1] * contrib
                l2 += colors[g, 2] * contrib

        u, v = uvs[i, 0], uvs[i, 1]
        if face_textured[f]:
            sx = chart[1, f] * u + chart[2, f] * v + chart[0, f]
            sy = chart[4, f] * u + chart[5, f] * v + chart[3, f]
            # charts are shifted positive at prepare time: truncation = floor
            col = np.int32(sx) & texture[1, f]
            row = np.int32(sy) & texture[2, f]
            texel = atlas[texture[0, f] + col + (row << texture[3, f])]
            # packed RGBA, little-endian: red in the low byte. `base` carries 1 / 255; a linear
            # response clipped at 1 (a soft roll-off would flatten the contrast SIFT needs)
            out_image[i, 0] = min(np.float32(texel & 255) * l0, _ONE)
            out_image[i, 1] = min(np.float32((texel >> 8) & 255) * l1, _ONE)
            out_image[i, 2] = min(np.float32((texel >> 16) & 255) * l2, _ONE)
        elif has_vc:  # interpolated vertex colours, unlit unless asked (captures hold the light)
            w0 = _ONE - u - v
            v0, v1, v2 = faces[f, 0], faces[f, 1], faces[f, 2]
            c0 = w0 * vertex_colors[v0, 0] + u * vertex_colors[v1, 0] + v * vertex_colors[v2, 0]
            c1 = w0 * vertex_colors[v0, 1] + u * vertex_colors[v1, 1] + v * vertex_colors[v2, 1]
            c2 = w0 * vertex_colors[v0, 2] + u * vertex_colors[v1, 2] + v * vertex_colors[v2, 2]
            if vertex_color_lighting:
                c0, c1, c2 = (min(c0 * l0 * _TO_BYTE, _ONE), min(c1 * l1 * _TO_BYTE, _ONE),
                              min(c2 * l2 * _TO_BYTE, _ONE))
            out_image[i, 0], out_image[i, 1], out_image[i, 2] = c0, c1, c2
        else:
            out_image[i, 0] = min(grey * l0 * _TO_BYTE, _ONE)
            out_image[i, 1] = min(grey * l1 * _TO_BYTE, _ONE)
            out_image[i, 2] = min(grey * l2 * _TO_BYTE, _ONE)
