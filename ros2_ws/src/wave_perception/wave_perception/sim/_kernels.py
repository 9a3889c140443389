"""Compiled (numba) per-pixel loops of the sea renderer (see render.py for what they compute).

The kernels reproduce the former numpy/OpenCV pipeline operation by operation, in the same
float32/float64 types, so that the images and the truth stay the same:
- bilinear lookups of float32 images follow OpenCV 5's remap of single-channel float32 images
  (weights from the exact fractional position, a fused multiply-add along each row and
  one between the rows);
- the float64 colour image is looked up like OpenCV's remap of float64 images (positions
  rounded to 1/32 px, float32 weight table, float64 sums).
No fastmath (no reassociation), IEEE division (error_model='numpy', as numpy) and no parallel
reductions: results depend only on the inputs and the build.
The kernels release the GIL, so the renderer runs the two cameras in two threads. They compile on
first use and are cached on disk (jit.py); compile time and the check against the former pipeline:
docs/sim.md#rendering-speed.
Units and frames: as in render.py (m, px, level-camera canvas rows/columns).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from wave_perception.jit import njit_cached

_jit = njit_cached


F32 = np.float32


@intrinsic
def _fma_f32(typingctx, a, b, c):
    """Fused multiply-add a * b + c of float32 numbers, rounded once (llvm.fma: one instruction with FMA3)."""
    if not all(x == types.float32 for x in (a, b, c)):
        return None
    sig = types.float32(types.float32, types.float32, types.float32)

    def codegen(context, builder, signature, args):
        f = ir.FloatType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(f, [f, f, f]), 'llvm.fma.f32')
        return builder.call(fn, args)

    return sig, codegen


@_jit
def _fma32(a, b, c):
    return _fma_f32(np.float32(a), np.float32(b), np.float32(c))


@_jit
def _lerp2(p00, p01, p10, p11, fx, fy):
    a = _fma32(fx, p01 - p00, p00)
    b = _fma32(fx, p11 - p10, p10)
    return _fma32(fy, b - a, a)


@_jit
def bilinear_replicate(img, x, y):
    """img (float32 2-D) at column x, row y (px), border replicated (cv2.BORDER_REPLICATE)."""
    H, W = img.shape
    xf = np.floor(x)
    yf = np.floor(y)
    fx = x - xf
    fy = y - yf
    x0 = min(max(int(xf), 0), W - 1)
    x1 = min(max(int(xf) + 1, 0), W - 1)
    y0 = min(max(int(yf), 0), H - 1)
    y1 = min(max(int(yf) + 1, 0), H - 1)
    return _lerp2(img[y0, x0], img[y0, x1], img[y1, x0], img[y1, x1], fx, fy)


@_jit
def bilinear_replicate4(img4, x, y):
    """The 4 channels of img4 (float32, rows x columns x 4) at column x, row y (px), border replicated."""
    H, W = img4.shape[0], img4.shape[1]
    xf = np.floor(x)
    yf = np.floor(y)
    fx = x - xf
    fy = y - yf
    x0 = min(max(int(xf), 0), W - 1)
    x1 = min(max(int(xf) + 1, 0), W - 1)
    y0 = min(max(int(yf), 0), H - 1)
    y1 = min(max(int(yf) + 1, 0), H - 1)
    return (
        _lerp2(img4[y0, x0, 0], img4[y0, x1, 0], img4[y1, x0, 0], img4[y1, x1, 0], fx, fy),
        _lerp2(img4[y0, x0, 1], img4[y0, x1, 1], img4[y1, x0, 1], img4[y1, x1, 1], fx, fy),
        _lerp2(img4[y0, x0, 2], img4[y0, x1, 2], img4[y1, x0, 2], img4[y1, x1, 2], fx, fy),
        _lerp2(img4[y0, x0, 3], img4[y0, x1, 3], img4[y1, x0, 3], img4[y1, x1, 3], fx, fy),
    )


@_jit
def bilinear_wrap(img, x, y):
    """img (float32 2-D, periodic, sides powers of two) at column x, row y (px) (cv2.BORDER_WRAP)."""
    H, W = img.shape
    xf = np.floor(x)
    yf = np.floor(y)
    fx = x - xf
    fy = y - yf
    x0 = int(xf) & (W - 1)  # W, H powers of two (the texture tile is 512 x 512)
    x1 = (int(xf) + 1) & (W - 1)
    y0 = int(yf) & (H - 1)
    y1 = (int(yf) + 1) & (H - 1)
    return _lerp2(img[y0, x0], img[y0, x1], img[y1, x0], img[y1, x1], fx, fy)


@_jit
def _at_const_t(img_t, xi, yi):
    # img_t is stored transposed (column, row); zero outside (cv2.BORDER_CONSTANT, value 0)
    W, H = img_t.shape
    if xi < 0 or xi >= W or yi < 0 or yi >= H:
        return np.float32(0.0)
    return img_t[xi, yi]


@_jit
def bilinear_const_t(img_t, x, y):
    """Transposed float32 image img_t[column, row] at (x, y) px, zero outside."""
    xf = np.floor(x)
    yf = np.floor(y)
    fx = x - xf
    fy = y - yf
    xi = int(xf)
    yi = int(yf)
    return _lerp2(
        _at_const_t(img_t, xi, yi),
        _at_const_t(img_t, xi + 1, yi),
        _at_const_t(img_t, xi, yi + 1),
        _at_const_t(img_t, xi + 1, yi + 1),
        fx,
        fy,
    )


@_jit
def nearest_const_t(img_t, x, y):
    """Transposed float32 image at the nearest pixel (ties to even, as cv2.INTER_NEAREST), zero outside."""
    return _at_const_t(img_t, int(np.rint(x)), int(np.rint(y)))


@_jit
def texture(tile, rel_x, rel_y, foot, r_ref, inv_r_ref, sl_tab, sr_tab, lsr_tab, off_u, off_v, cyaw, syaw):
    """World-tied LOD texture (float64, std ~1) at horizontal offset (rel_x, rel_y) m from the rig centre.

    Octave tables (32 entries, see StereoRenderer._texture_params): texels per m across (sl_tab)
    and along (sr_tab) the view, LAMBDA_TEX / sr_tab, and the float64-derived offsets off_u, off_v.
    foot: m of water per canvas row along the view (octaves whose range period would cover
    fewer than 4 rows fade out).
    """
    n = tile.shape[0]
    R = np.sqrt(rel_x * rel_x + rel_y * rel_y)
    lev = np.log2(max(R, r_ref) * inv_r_ref)
    oi = min(int(lev), 30)
    frac = np.float64(lev) - np.float64(oi)
    a_rel = -rel_x * syaw + rel_y * cyaw
    b_rel = rel_x * cyaw + rel_y * syaw
    inv_f = np.float32(1.0) / max(foot, np.float32(1e-6))
    fn = np.float32(n)
    inv_n = np.float32(1.0 / n)
    acc = 0.0
    for k in range(2):
        o = oi + k
        U = a_rel * sl_tab[o] + off_u[o]
        V = b_rel * sr_tab[o] + off_v[o]
        U -= fn * np.floor(U * inv_n)
        V -= fn * np.floor(V * inv_n)
        val = bilinear_wrap(tile, U, V)
        wk = (1.0 - frac) if k == 0 else frac
        # rows per range period = (LAMBDA_TEX / sr) / foot: full weight from 4 rows, none below 2
        g = (lsr_tab[o] * inv_f - np.float32(2.0)) * np.float32(0.5)
        g = min(max(g, np.float32(0.0)), np.float32(1.0))
        acc += (wk * np.float64(g)) * np.float64(val)
    w0 = 1.0 - frac
    return acc / math.sqrt(w0 * w0 + frac * frac)


@_jit
def level_columns(
    eta,
    fields,
    has_xi,
    Z32,
    gx,
    zs,
    invZ,
    s,
    gy0,
    hx0,
    hy0,
    inv_sp,
    v0,
    Hc,
    fpx,
    h,
    fh,
    fh4,
    zl0,
    zl1,
    xl0,
    xl1,
    ef0,
    ef1,
    el0,
    el1,
    cx_rel,
    cy_rel,
    cz,
    tile,
    r_ref,
    inv_r_ref,
    sl_tab,
    sr_tab,
    lsr_tab,
    off_u,
    off_v,
    cyaw,
    syaw,
    sin_rough,
    contrast,
    sun,
    glint_on,
    foam_on,
    wc_slope,
    foam_h,
    hz,
    zn,
    water_rgb,
    rgb_t,
    alpha_t,
    invz_t,
    edge_t,
):
    """Render the level canvas column by column (voxel-space walk, hit refinement, shading).

    eta: surface grid (float32, m); fields: the grid's (d eta/dx_local, d eta/dy_local, xi_fwd,
    xi_left) stacked on the last axis (xi used only if has_xi).

    Per column w (lateral slope s[w]): walk the K march samples (distance Z32, grid column gx,
    grid row gy0 - zs * s), project them to rows, keep the running minimum, give each canvas row
    the first sample covering it, interpolate the hit between that sample and the previous one,
    fill the flat far sea, and shade. Outputs are transposed [column, row]: rgb_t (float64,
    premultiplied by alpha), alpha_t, invz_t (1/Z of the level camera, 0 off water), edge_t
    (1 on both rows of a depth discontinuity).
    """
    K = Z32.shape[0]
    Wc = s.shape[0]
    vrow = np.empty(K, np.float32)
    es = np.empty(K, np.float32)
    hcum = np.empty(K, np.float32)
    kstar = np.empty(Hc, np.int64)
    zh = np.empty(Hc, np.float32)
    eh = np.empty(Hc, np.float32)
    hk = np.empty(Hc, np.float32)
    hit = np.empty(Hc, np.bool_)
    far = np.empty(Hc, np.bool_)
    water = np.empty(Hc, np.bool_)
    f_v0 = np.float32(-v0)
    f_f = np.float32(fpx)
    f_h = np.float32(h)
    f_inv_sp = np.float32(inv_sp)
    hr = -v0
    big = np.float32(1e5)
    for w in range(Wc):
        sw = s[w]
        # ---- walk: rows of the samples, running minimum, first sample covering each row
        for r in range(Hc):
            kstar[r] = K
        upper = Hc
        cm = np.float32(0.0)
        prev_c = np.iinfo(np.int32).max
        hsum = np.float32(0.0)
        for k in range(K):  # no loop-carried dependency: the lookups overlap
            e = bilinear_replicate(eta, gx[k], gy0 - zs[k] * sw)
            es[k] = e
            vrow[k] = min(max(f_v0 + (f_f * (f_h - e)) * invZ[k], -big), big)
        for k in range(K):
            v = vrow[k]
            if k == 0:
                cm = v
            else:
                if v > cm:
                    hsum += np.float32(1.0)  # behind the running minimum: hidden water
                cm = min(cm, v)
            hcum[k] = hsum
            c = int(math.ceil(cm))  # ceil(cm) <= r  <=>  cm <= r for integer rows r
            if c < prev_c and c >= 0 and c < Hc:
                for r in range(c, upper):
                    kstar[r] = k
                upper = c
            prev_c = c
        # ---- hits: interpolate between the covering sample and the previous one
        for r in range(Hc):
            ks = kstar[r]
            kc = min(ks, K - 1)
            kp = max(kc - 1, 0)
            rf = np.float32(r)
            v_k = vrow[kc]
            v_p = vrow[kp]
            den = v_p - v_k
            if kc > 0 and den > 0:
                tt = (v_p - rf) / den
            else:
                tt = np.float32(1.0)
            tt = min(max(tt, np.float32(0.0)), np.float32(1.0))
            zk = Z32[kc]
            zp = Z32[kp]
            z = zp + tt * (zk - zp)
            el = es[kp] + tt * (es[kc] - es[kp])
            ht = ks < K
            vl = rf + np.float32(v0)
            fr = (not ht) and vl > 0
            if fr:  # flat sea beyond max_range, between the last sample and the horizon row
                z = np.float32(fh) / max(vl, np.float32(1e-3))
                el = np.float32(0.0)
            wt = ht or fr
            a = np.float32(1.0) if wt else np.float32(0.0)
            if r == hr and not ht:  # horizon row: half covered by the far sea
                a = np.float32(0.5)
                z = np.float32(fh4)
            zh[r] = z
            eh[r] = el
            hit[r] = ht
            far[r] = fr
            water[r] = wt
            alpha_t[w, r] = a
            invz_t[w, r] = (np.float32(1.0) / z) if wt else np.float32(0.0)
            hk[r] = hcum[kc]
        # ---- shading
        dirx = np.float32(zl0) + sw * np.float32(xl0)
        diry = np.float32(zl1) + sw * np.float32(xl1)
        s_sp = sw * f_inv_sp
        for r in range(Hc):
            z = zh[r]
            dxw = z * dirx
            dyw = z * diry
            hx = hx0 + z * f_inv_sp
            hy = hy0 - z * s_sp
            sf, sl, xf, xq = bilinear_replicate4(fields, hx, hy)
            if far[r]:
                sf = np.float32(0.0)
                sl = np.float32(0.0)
            gxw = sf * ef0 + sl * el0
            gyw = sf * ef1 + sl * el1
            if r < Hc - 1:
                foot = abs(z - zh[r + 1])
            else:
                foot = abs(zh[r - 1] - z)
            if has_xi:
                tdx = dxw - (xf * ef0 + xq * el0)
                tdy = dyw - (xf * ef1 + xq * el1)
            else:
                tdx = dxw
                tdy = dyw
            # unit normal (-gx, -gy, 1)/|.| and unit view direction
            inv_n = np.float32(1.0) / np.sqrt(gxw * gxw + gyw * gyw + np.float32(1.0))
            nx = -gxw * inv_n
            ny = -gyw * inv_n
            nz = inv_n
            vz = eh[r] - cz
            inv_v = np.float32(1.0) / np.sqrt(dxw * dxw + dyw * dyw + vz * vz)
            vx = dxw * inv_v
            vy = dyw * inv_v
            vz = vz * inv_v
            cos_i = -(vx * nx + vy * ny + vz * nz)
            # unresolved roughness: facets are never more grazing than rms_roughness
            cos_c = min(max(cos_i, sin_rough), np.float32(1.0))
            two_c = np.float32(2.0) * cos_i
            rx = vx + two_c * nx
            ry = vy + two_c * ny
            rz = max(vz + two_c * nz, sin_rough)
            one_m = np.float32(1.0) - cos_c
            om2 = one_m * one_m
            F = np.float32(0.02) + np.float32(0.98) * om2 * om2 * one_m
            w_sky = np.float32(1.0) - np.exp(-rz / np.float32(0.35))  # sky gradient by the reflection's elevation
            body_w = np.float32(0.75) + np.float32(0.5) * nz
            tex = texture(
                tile,
                tdx + cx_rel,
                tdy + cy_rel,
                foot,
                r_ref,
                inv_r_ref,
                sl_tab,
                sr_tab,
                lsr_tab,
                off_u,
                off_v,
                cyaw,
                syaw,
            )
            mod = 1.0 + np.float64(contrast) * tex
            glint = np.float32(0.0)
            if glint_on:
                x = rx * sun[0] + ry * sun[1] + rz * sun[2]
                x = min(max(x, np.float32(0.0)), np.float32(1.0))
                for _ in range(8):  # x^256: a narrow specular lobe
                    x = x * x
                glint = F * x * np.float32(2500.0)
            foam = 0.0
            if foam_on:
                slope = np.sqrt(gxw * gxw + gyw * gyw)
                f1 = min(max((slope - wc_slope) / np.float32(0.15), np.float32(0.0)), np.float32(1.0))
                f2 = min(max(eh[r] / foam_h, np.float32(0.0)), np.float32(1.0))
                f3 = min(max(0.6000000238418579 + 0.5 * tex, 0.0), 1.0)
                foam = np.float64(f1 * f2) * f3
            one_mf = np.float32(1.0) - F
            a = np.float64(alpha_t[w, r])
            for ch in range(3):
                sky_c = hz[ch] + (zn[ch] - hz[ch]) * w_sky
                col = np.float64(F * sky_c + one_mf * (water_rgb[ch] * body_w)) * mod
                if glint_on:
                    col += np.float64(glint)
                if foam_on:
                    col += foam * (235.0 - col)
                rgb_t[w, r, ch] = col * a
        # ---- depth edges: rows r, r+1 straddle an occlusion edge when hidden water lies between their hits
        for r in range(Hc):
            edge_t[w, r] = np.float32(0.0)
        for r in range(Hc - 1):
            if (
                (hk[r] - hk[r + 1]) > 0
                and hit[r]
                and hit[r + 1]
                and abs(invz_t[w, r] - invz_t[w, r + 1]) > np.float32(0.01) * invz_t[w, r]
            ):
                edge_t[w, r] = np.float32(1.0)
                edge_t[w, r + 1] = np.float32(1.0)


@_jit
def frame_maps(xn, yn, inv_norm, M, R2, fpx, u0, v0, hz, zn, mx, my, inv_dz, sky):
    """Per real pixel: its position (mx, my) on the level canvas, 1/dz (level depth -> real depth)
    and the sky colour by the ray's elevation (float32 RGB)."""
    H, W = xn.shape
    for i in range(H):
        for j in range(W):
            x = xn[i, j]
            y = yn[i, j]
            d0 = M[0, 0] * x + M[0, 1] * y + M[0, 2]
            d1 = M[1, 0] * x + M[1, 1] * y + M[1, 2]
            dz = M[2, 0] * x + M[2, 1] * y + M[2, 2]
            if dz > 1e-6:
                idz = np.float32(1.0 / dz)
                mx[i, j] = np.float32(fpx * d0 * np.float64(idz) - u0)
                my[i, j] = np.float32(fpx * d1 * np.float64(idz) - v0)
            else:
                idz = np.float32(0.0)
                mx[i, j] = np.float32(-10.0)
                my[i, j] = np.float32(-10.0)
            inv_dz[i, j] = idz
            sin_el = (R2[0] * x + R2[1] * y + R2[2]) * np.float64(inv_norm[i, j])
            w = 1.0 - math.exp(-max(sin_el, 0.0) / 0.3499999940395355)
            for ch in range(3):
                sky[i, j, ch] = np.float32(np.float64(hz[ch]) + np.float64(zn[ch] - hz[ch]) * w)


@_jit
def _quad_t(img_t, xi, yi):
    # the 2x2 block at column xi, row yi of a transposed image, zero outside
    W, H = img_t.shape[0], img_t.shape[1]
    if xi >= 0 and yi >= 0 and xi + 1 < W and yi + 1 < H:
        return img_t[xi, yi], img_t[xi + 1, yi], img_t[xi, yi + 1], img_t[xi + 1, yi + 1]
    if xi + 1 < 0 or yi + 1 < 0 or xi >= W or yi >= H:
        z = np.float32(0.0)
        return z, z, z, z
    return (
        _at_const_t(img_t, xi, yi),
        _at_const_t(img_t, xi + 1, yi),
        _at_const_t(img_t, xi, yi + 1),
        _at_const_t(img_t, xi + 1, yi + 1),
    )


@_jit
def composite(rgb_t, alpha_t, invz_t, edge_t, mx, my, inv_dz, sky, wtab, out_rgb, out_alpha, out_z):
    """Map one camera's level canvas into the real image: colour over the sky (uint8), alpha and depth Z (m).

    Inverse depth is bilinear (exact for planes), the nearest sample next to depth edges,
    NaN unless the 2x2 neighbourhood is all water.
    """
    H, W = mx.shape
    Wc, Hc = alpha_t.shape
    # column-major walk: consecutive pixels read neighbouring rows of the transposed canvas
    for j in range(W):
        for i in range(H):
            x = mx[i, j]
            y = my[i, j]
            xf = np.floor(x)
            yf = np.floor(y)
            fx = x - xf
            fy = y - yf
            xi = int(xf)
            yi = int(yf)
            p00, p01, p10, p11 = _quad_t(alpha_t, xi, yi)
            a = _lerp2(p00, p01, p10, p11, fx, fy)
            # colour: float64 image, positions on a 1/32 px grid (as cv2.remap of float64 images)
            X = int(np.rint(x * np.float32(32.0)))
            Y = int(np.rint(y * np.float32(32.0)))
            ix = X >> 5
            iy = Y >> 5
            t = (Y & 31) * 32 + (X & 31)
            w0 = np.float64(wtab[t, 0])
            w1 = np.float64(wtab[t, 1])
            w2 = np.float64(wtab[t, 2])
            w3 = np.float64(wtab[t, 3])
            inside = ix >= 0 and iy >= 0 and ix + 1 < Wc and iy + 1 < Hc
            outside = ix + 1 < 0 or iy + 1 < 0 or ix >= Wc or iy >= Hc
            one_a = np.float32(1.0) - a
            for ch in range(3):
                if outside:
                    acc = 0.0
                elif inside:
                    acc = (
                        rgb_t[ix, iy, ch] * w0
                        + rgb_t[ix + 1, iy, ch] * w1
                        + rgb_t[ix, iy + 1, ch] * w2
                        + rgb_t[ix + 1, iy + 1, ch] * w3
                    )
                else:
                    acc = 0.0
                    for q in range(4):
                        xx = ix + (q & 1)
                        yy = iy + (q >> 1)
                        if xx >= 0 and xx < Wc and yy >= 0 and yy < Hc:
                            acc += rgb_t[xx, yy, ch] * np.float64(wtab[t, q])
                v = acc + np.float64(one_a * sky[i, j, ch]) + 0.5
                v = min(max(v, 0.0), 255.0)
                out_rgb[i, j, ch] = np.uint8(int(v))
            out_alpha[i, j] = a
            e00, e01, e10, e11 = _quad_t(edge_t, xi, yi)
            if _lerp2(e00, e01, e10, e11, fx, fy) > 0:
                iz = nearest_const_t(invz_t, x, y)
            else:
                q00, q01, q10, q11 = _quad_t(invz_t, xi, yi)
                iz = _lerp2(q00, q01, q10, q11, fx, fy)
            if a > np.float32(0.9995) and iz > 0:
                out_z[i, j] = inv_dz[i, j] / iz
            else:
                out_z[i, j] = np.float32(np.nan)


@_jit
def _far_if_nan(z):
    return z if np.isfinite(z) else np.float32(np.inf)


@_jit
def occlusion(disp, depth, depth_r, horizontal, occl, oof):
    """Occlusion and out-of-frame masks of the primary camera (see render.py for the definitions).

    A valid pixel (finite disparity d, px) projects to (u - d, v) (horizontal rig) or (u, v - d)
    (vertical rig) in the other image; it is out of frame outside the image, occluded when the
    other camera's depth there -- the maximum over the 2x2 pixels at the floor of the projected
    position, so that only a surface clearly nearer on all four sides counts -- is < 0.97 of its own.
    """
    H, W = disp.shape
    f_w = np.float32(W - 0.5)
    f_h = np.float32(H - 0.5)
    lo = np.float32(-0.5)
    for i in range(H):
        for j in range(W):
            dv = disp[i, j]
            valid = np.isfinite(dv)
            d = dv if valid else np.float32(0.0)
            if horizontal:
                u2 = np.float32(j) - d
                v2 = np.float32(i)
            else:
                u2 = np.float32(j)
                v2 = np.float32(i) - d
            o = valid and (u2 < lo or u2 > f_w or v2 < lo or v2 > f_h)
            xi = min(max(int(np.floor(u2)), 0), W - 2)
            yi = min(max(int(np.floor(v2)), 0), H - 2)
            m = max(
                max(_far_if_nan(depth_r[yi, xi]), _far_if_nan(depth_r[yi, xi + 1])),
                max(_far_if_nan(depth_r[yi + 1, xi]), _far_if_nan(depth_r[yi + 1, xi + 1])),
            )
            oof[i, j] = o
            occl[i, j] = valid and not o and m < depth[i, j] * np.float32(0.97)


@_jit
def matmul_f32(a, b, out):
    """out = a @ b (float32), each element summed over k in order; single-threaded on purpose:
    BLAS worker threads keep spinning after a product and compete with the two render threads."""
    n, m = a.shape
    p = b.shape[1]
    out[:] = np.float32(0.0)
    n4 = n - n % 4
    for i0 in range(0, n4, 4):  # four rows share each load of b
        o0 = out[i0]
        o1 = out[i0 + 1]
        o2 = out[i0 + 2]
        o3 = out[i0 + 3]
        for k in range(m):
            a0 = a[i0, k]
            a1 = a[i0 + 1, k]
            a2 = a[i0 + 2, k]
            a3 = a[i0 + 3, k]
            bk = b[k]
            for j in range(p):  # independent over j: vectorises without reassociation
                bkj = bk[j]
                o0[j] += a0 * bkj
                o1[j] += a1 * bkj
                o2[j] += a2 * bkj
                o3[j] += a3 * bkj
    for i in range(n4, n):
        for k in range(m):
            aik = a[i, k]
            for j in range(p):
                out[i, j] += aik * b[k, j]


@_jit
def crest_height(eta, out, prominence):
    """Trough-to-crest heights along each row of eta (rows: lateral positions, columns: along
    the horizontal viewing axis) at every local maximum, 0 elsewhere. The trough on each side is
    the lowest point met before a higher crest (or the row's end), so a ripple on a wave's face
    does not cut the wave short. out: the crest minus the mean of the two troughs; prominence:
    the crest minus the higher trough (a shoulder on a bigger wave's face has a small one).
    eta, out, prominence: (ny, nx) float32, m."""
    ny, nx = eta.shape
    for i in range(ny):
        for j in range(nx):
            out[i, j] = 0.0
            prominence[i, j] = 0.0
        for j in range(1, nx - 1):
            e = eta[i, j]
            if not (e > eta[i, j - 1] and e >= eta[i, j + 1]):
                continue
            lo_left = e
            k = j - 1
            while k >= 0 and eta[i, k] <= e:
                if eta[i, k] < lo_left:
                    lo_left = eta[i, k]
                k -= 1
            lo_right = e
            k = j + 1
            while k < nx and eta[i, k] <= e:
                if eta[i, k] < lo_right:
                    lo_right = eta[i, k]
                k += 1
            out[i, j] = e - 0.5 * (lo_left + lo_right)
            prominence[i, j] = e - max(lo_left, lo_right)
