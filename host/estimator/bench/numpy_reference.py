#!/usr/bin/python3
"""Plain numpy implementation of the estimator's photometric pass (flat-field eq. 6, the
robust selection, least-squares normals eq. 4, reflectance LS average and sigma = M rho'):
"what a researcher would write", the benchmark's peer (issue 6).  Two modes:

    python3 numpy_reference.py --stack STACK_DIR --basis BASIS.csv --out DIR
        reads a manifest stack written by `impasto simulate --format tiff` (the very files
        `impasto reconstruct` reads; 16-bit TIFF through tifffile), runs the pass with the
        stack's near-lamp geometry (a light direction per pixel from position_mm and the pixel
        pitch), writes DIR/normals.tif and DIR/coefficients.tif (3-channel float32) for
        `impasto evaluate ... --normals --coefficients`, and prints the pass's time.  Timed:
        directions, flat-field, selection, normals, reflectance, in memory -- reading the
        files and writing the results are not timed (like the C++ "photometric_pass" stage).
    python3 numpy_reference.py [--size WxH] [--check DIR]
        synthesises the stack of estimator_bench.cpp (same formulas, same hash noise) and,
        with --check DIR, compares its normals with the C++ ones dumped by
        `impasto_estimator_bench --dump DIR` (256 x 256); used by run_estimator_bench.sh.

Simplifications against the C++ pass (stated so the ratio is read fairly): a removal that
breaks the min-kept / condition bound is skipped instead of trying the next candidate, the
bounded reflectance solve is not applied (sigma = M rho' as is), and directions are exact per
pixel (the C++ pass uses one per tile, within 0.02 degrees).  The synthetic mode also skips
the re-admission loop (it never triggers there: all 9 lamps light every pixel).
"""
import argparse
import json
import pathlib
import sys
import time

import numpy as np

W_REF, FLOOR_REL = 0.99, 1e-4
W2, MIN_KEPT, MAX_SQRT_COND = 0.1, 4, 6.0
LO, HI, CONE_COS, DROPS, REJECTIONS = 0.15, 0.3, np.cos(np.radians(50.0)), 3, 3


def booth_lights():
    t = np.radians(45.0)
    l = [[0.0, 0.0, 1.0]]
    for k in range(8):
        a = k * np.pi / 4
        l.append([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)])
    return np.array(l)


def hash01(k):
    k = k.copy()
    k ^= k >> np.uint64(33)
    k *= np.uint64(0xff51afd7ed558ccd)
    k ^= k >> np.uint64(33)
    k *= np.uint64(0xc4ceb9fe1a85ec53)
    k ^= k >> np.uint64(33)
    return (k >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def synthesise(w, h):
    L = booth_lights()
    y, x = np.mgrid[0:h, 0:w]
    u = 0.6 * np.sin(x * 0.05) * np.cos(y * 0.043)
    v = 0.6 * np.cos(x * 0.037) * np.sin(y * 0.051)
    n = np.stack([u, v, np.ones_like(u)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    albedo = np.array([[0.6, 0.5, 0.4], [0.2, 0.3, 0.6], [0.8, 0.75, 0.7], [0.1, 0.4, 0.15]])
    region = ((x // 97) + (y // 89)) % 4
    a = albedo[region]  # h, w, 3
    frames = np.empty((h, w, 9, 3), np.uint16)
    white = np.empty((h, w, 9, 3), np.uint16)
    pix = (y.astype(np.uint64) * np.uint64(w) + x.astype(np.uint64))
    for j in range(9):
        c = np.maximum(0.0, n @ L[j])
        for k in range(3):
            key = (pix * np.uint64(16) + np.uint64(j)) * np.uint64(4) + np.uint64(k)
            val = 256.0 + 40000.0 * a[..., k] * c + (hash01(key) - 0.5) * 40.0
            frames[..., j, k] = np.clip(np.round(val), 0, 65535)
            wv = 256.0 + 40000.0 * 0.99 * L[j, 2] + (hash01(key ^ np.uint64(0x5555)) - 0.5) * 40.0
            white[..., j, k] = np.round(wv)
    dark = np.full((h, w, 3), 256, np.uint16)
    return frames.reshape(-1, 9, 3), white.reshape(-1, 9, 3), dark.reshape(-1, 3), L


def subset_table(L):
    m = np.arange(512)
    kept = ((m[:, None] >> np.arange(9)) & 1).astype(np.float64)
    ltl = np.einsum('mj,ja,jb->mab', kept, L, L)
    ev, evec = np.linalg.eigh(ltl)
    solvable = (kept.sum(1) >= 3) & (ev[:, 0] > 1e-6 * ev[:, 2])
    safe = np.where(solvable[:, None], ev, 1.0)
    inv = np.einsum('mab,mb,mcb->mac', evec, 1.0 / safe, evec)
    pinv = np.einsum('mab,jb,mj->maj', inv, L, kept)
    hat = np.einsum('ja,maj->mj', L, pinv)
    cond = np.where(solvable, np.sqrt(np.abs(ev[:, 2] / np.where(ev[:, 0] > 0, ev[:, 0], 1e-30))), 1e6)
    return pinv.astype(np.float32), hat.astype(np.float32), cond.astype(np.float32), solvable


def estimate(frames, white, dark, L, M):
    Lf = L.astype(np.float32)
    pinv, hat, cond, solvable = subset_table(L)
    d = dark[:, None, :].astype(np.float32)
    num = frames.astype(np.float32) - d
    den = white.astype(np.float32) - d
    f = num * (W_REF * Lf[None, :, 2:3]) / den                       # eq. (6)
    sat = (frames >= 0.98 * 65535).any(-1)
    floor = num[..., 1] < FLOOR_REL * (65535 - 256)
    mean = f.mean(-1)
    g = f[..., 1]
    rho_bar = mean.mean(-1, keepdims=True)
    kept = ~sat & ~floor & ~(mean < W2 * rho_bar)
    bits = (1 << np.arange(9)).astype(np.int64)
    mask = (kept * bits).sum(-1)
    count = kept.sum(-1)
    q = Lf + np.array([0, 0, 1], np.float32)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    rows = np.arange(len(g))

    def fit(mask):
        return np.einsum('naj,nj->na', pinv[mask], g)

    def try_remove(j, ok):
        nonlocal mask, count
        trial = mask & ~(1 << j)
        ok &= (count - 1 >= MIN_KEPT) & solvable[trial] & (cond[trial] <= MAX_SQRT_COND)
        mask = np.where(ok, trial, mask)
        count = count - ok
        kept[rows[ok], j[ok]] = False

    for _ in range(DROPS):                                            # model-based highlights
        b = fit(mask)
        alb = np.linalg.norm(b, axis=-1, keepdims=True) + 1e-30
        c = (b @ q.T) / alb
        omh = 1 - hat[mask]
        pos = g - b @ Lf.T > 0
        c = np.where(kept & pos & (omh >= 1e-3) & (c > CONE_COS), c, -2)
        j = c.argmax(-1)
        try_remove(j, c[rows, j] > -2)
    for _ in range(REJECTIONS):                                       # LOO residuals
        b = fit(mask)
        alb = np.linalg.norm(b, axis=-1, keepdims=True) + 1e-30
        pred = b @ Lf.T
        omh = 1 - hat[mask]
        loo = (g - pred) / np.maximum(omh, 1e-3)
        score = np.where(loo > 0, loo / (HI * alb), -loo / (LO * alb))
        score = np.where(pred <= 0, np.inf, score)
        score = np.where(kept & (omh >= 1e-3), score, -1)
        j = score.argmax(-1)
        try_remove(j, score[rows, j] > 1)
    b = fit(mask)
    alb = np.linalg.norm(b, axis=-1, keepdims=True)
    valid = solvable[mask] & (alb[:, 0] > 1e-6)
    n = b / np.where(alb > 0, alb, 1)
    cos = n @ Lf.T
    wgt = np.where(kept & (cos > 0.05), cos, 0)
    rho = np.einsum('nj,njc->nc', wgt, f) / np.maximum((wgt * wgt).sum(-1, keepdims=True), 1e-30)
    sigma = rho @ M.T
    n = np.where(valid[:, None], n, np.array([0, 0, 1], np.float32))
    return n, sigma, valid


# --- stack mode: the files `impasto reconstruct` reads ------------------------------------
WL = np.arange(400.0, 701.0, 5.0)  # the canonical grid, 400-700 nm / 5 nm (spectral/grid.h)
SAT_FRACTION, CONE_MIN_FRACTION, MIN_OMH, MIN_NZ, MIN_COS = 0.98, 0.005, 1e-3, -0.2, 0.05
CHUNK = 1 << 18  # pixels per vectorised block: bounds memory at 24 MP


def fail(where, why):
    sys.exit(f'numpy_reference: {where}: {why}')


def read_columns(path):
    """A calibration CSV (comments '#', a header, wavelength_nm first) resampled to WL."""
    rows = [r for r in pathlib.Path(path).read_text().splitlines()
            if r.strip() and not r.startswith('#')]
    try:
        data = np.array([[float(v) for v in r.split(',')] for r in rows[1:]])
    except ValueError as e:
        fail(path, f'not a numeric CSV ({e})')
    if data.ndim != 2 or data.shape[1] < 2 or data[0, 0] > WL[0] or data[-1, 0] < WL[-1]:
        fail(path, 'needs wavelength_nm plus columns covering 400-700 nm')
    return np.stack([np.interp(WL, data[:, 0], data[:, k]) for k in range(1, data.shape[1])], -1)


def read_stack(d):
    import tifffile  # stack mode only; pinned in the bench venv (run_bench.sh)
    d = pathlib.Path(d)
    try:
        m = json.loads((d / 'manifest.json').read_text())
    except (OSError, ValueError) as e:
        fail(d / 'manifest.json', e)

    def img(rel):
        p = d / rel
        if p.suffix.lower() not in ('.tif', '.tiff'):
            fail(p, 'only TIFF frames are read (impasto simulate --format tiff)')
        a = tifffile.imread(p)
        return np.repeat(a[..., None], 3, -1) if a.ndim == 2 else a

    st = argparse.Namespace()
    first = img(m['frames'][0]['file'])
    st.h, st.w = first.shape[:2]
    # Pixel-major (N, J, 3) so that each block is contiguous; arranging is part of reading.
    st.frames = np.stack([img(f['file']) for f in m['frames']], 2).reshape(st.h * st.w, -1, 3)
    st.whites = (np.stack([img(w) for w in m['white']], 2).reshape(st.h * st.w, -1, 3)
                 if m.get('white') else None)
    st.dark = img(m['dark']).reshape(-1, 3) if m.get('dark') else None
    lamps = [f['lamp'] for f in m['frames']]
    st.dirs = np.array([lp['direction'] for lp in lamps], float)
    st.dirs /= np.linalg.norm(st.dirs, axis=1, keepdims=True)
    st.pos = np.array([lp.get('position_mm') or [np.nan] * 3 for lp in lamps], float)
    st.pitch = float(m.get('pixel_pitch_mm', 0.0))
    st.near = bool(np.isfinite(st.pos).all() and st.pitch > 0)
    st.rgb = np.array([lp.get('rgb_intensity', [1.0, 1.0, 1.0]) for lp in lamps], np.float32)
    st.black, st.white_level = float(m.get('black_level', 0.0)), float(m.get('white_level', 65535.0))
    st.rho_w = float(m.get('white_reflectance', 1.0))
    cal = pathlib.Path(__file__).resolve().parents[3] / 'calibration' / 'data'
    cam, ill = m.get('camera', {}), m.get('illuminant', {})
    st.camera = read_columns(d / cam['file'] if 'file' in cam else cal / 'cameras' / (
        cam.get('name', 'Canon EOS 5D Mark II').lower().replace(' ', '_') + '.csv'))
    st.illuminant = read_columns(d / ill['spd_file'] if 'spd_file' in ill else
                                 cal / 'illuminants' / (ill.get('name', 'A') + '.csv'))[:, 0]
    if st.dark is not None:  # read noise: MAD of horizontal neighbour differences of G
        dg = st.dark[:, 1].reshape(st.h, st.w).astype(np.float64)
        sigma = 1.4826 * np.median(np.abs(np.diff(dg, axis=1))) / np.sqrt(2.0)
    else:
        sigma = 0.0
    st.floor = max(5.0 * np.sqrt(2.0) * sigma, 1e-4 * (st.white_level - st.black))
    return st


def solve_matrix(st, basis):
    """M = H^-1, h_ij = sum E S_j R_i / sum E R_i (eq. 7 over the white board's response)."""
    er = st.illuminant[:, None] * st.camera[:, :3]                      # 61 x 3 (i)
    h = (er.T @ basis) / er.sum(0)[:, None]                             # 3 (i) x 3 (j)
    return np.linalg.inv(h).astype(np.float32)


def fit(L, kept, g, with_cond=False):
    """Least squares b = (L^T K L)^-1 L^T K g per pixel (eq. 4), hat diagonals, and (when
    asked: an eigen-decomposition per pixel) sqrt cond(L^T K L)."""
    Lk = L * kept[..., None]
    A = np.matmul(Lk.transpose(0, 2, 1), L)
    if with_cond:
        ev = np.linalg.eigvalsh(A)
        ok = (kept.sum(1) >= 3) & (ev[:, 0] > 1e-6 * ev[:, 2])
        cond = np.where(ok, np.sqrt(np.abs(ev[:, 2]) / np.where(ok, ev[:, 0], 1.0)), np.inf)
    else:  # rank 3: det = product of the eigenvalues, against the trace's scale
        tr = np.trace(A, axis1=1, axis2=2)
        ok = (kept.sum(1) >= 3) & (np.linalg.det(A) > 1e-9 * tr ** 3)
        cond = None
    inv = np.linalg.inv(np.where(ok[:, None, None], A, np.eye(3, dtype=A.dtype)))
    b = np.matmul(inv, np.matmul(Lk.transpose(0, 2, 1), g[..., None]))[..., 0]
    hat = (np.matmul(L, inv) * L).sum(-1) * kept
    return b, hat, cond, ok


def predict(b, L):
    return np.matmul(L, b[..., None])[..., 0]


def remove_where(L, kept, g, j, want, count):
    """Drop light j where `want`, unless the reduced set is unsolvable or too ill-conditioned."""
    idx = np.nonzero(want)[0]
    if idx.size == 0:
        return
    trial = kept[idx].copy()
    trial[np.arange(idx.size), j[idx]] = False
    _, _, cond, ok = fit(L[idx], trial, g[idx], with_cond=True)
    good = ok & (cond <= MAX_SQRT_COND)
    kept[idx[good]] = trial[good]
    count[idx[good]] -= 1


def readmit_where(L, kept, readmit, g, mean, rho_bar, count, target):
    """Min kept count and sqrt-cond bound: the dropped (not floor) sample with the smallest
    residual against the current fit comes back until both hold (docs/estimator.md)."""
    idx = np.arange(len(kept))
    for _ in range(kept.shape[1]):
        b, _, cond, ok = fit(L[idx], kept[idx], g[idx], with_cond=True)
        need = (count[idx] < target[idx]) | (cond > MAX_SQRT_COND)
        cand = readmit[idx] & need[:, None]
        has = cand.any(1)
        if not has.any():
            return
        idx, cand, b, ok = idx[has], cand[has], b[has], ok[has]
        e = np.where(ok[:, None], np.abs(g[idx] - predict(b, L[idx])),
                     np.abs(mean[idx] - rho_bar[idx, None]))
        j = np.where(cand, e, np.inf).argmin(1)
        kept[idx, j] = True
        readmit[idx, j] = False
        count[idx] += 1


def pass_block(st, M, lo, hi):
    I = st.frames[lo:hi].astype(np.float32)
    n_px, n_l = I.shape[:2]
    rows = np.arange(n_px)
    D = st.dark[lo:hi, None, :].astype(np.float32) if st.dark is not None else np.float32(st.black)
    if st.near:  # canvas frame: origin at the centre, x right, y up, mm (docs/manifest.md)
        y, x = np.divmod(np.arange(lo, hi), st.w)
        P = np.stack([(x + 0.5 - 0.5 * st.w) * st.pitch, (0.5 * st.h - y - 0.5) * st.pitch,
                      np.zeros(n_px)], -1)
        L = st.pos[None] - P[:, None]
        L = (L / np.linalg.norm(L, axis=-1, keepdims=True)).astype(np.float32)
    else:
        L = np.broadcast_to(st.dirs.astype(np.float32), (n_px, n_l, 3))
    sat_code = SAT_FRACTION * st.white_level
    num = I - D
    if st.whites is not None:                                           # eq. (6)
        Wb = st.whites[lo:hi].astype(np.float32)
        den = Wb - D
        bad = ((Wb >= sat_code) | (den <= st.floor)).any(-1)
        f = np.where(bad[..., None], 0, num * (st.rho_w * L[..., 2:3]) / np.where(den > 0, den, 1))
    else:
        bad = np.zeros((n_px, n_l), bool)
        f = num / (st.rgb[None] * (st.white_level - st.black))
    sat = (I >= sat_code).any(-1)
    below = ~bad & (num[..., 1] < st.floor)
    mean, g = f.mean(-1), f[..., 1]
    rho_bar = (mean * ~bad).sum(1) / np.maximum((~bad).sum(1), 1)
    dropped = below | (mean < W2 * rho_bar[:, None])                    # shadows (w2, floor)
    kept = ~bad & ~sat & ~dropped
    readmit = ~bad & ~sat & dropped & ~below
    usable = (~bad & ~sat).sum(1)
    count = kept.sum(1)
    readmit_where(L, kept, readmit, g, mean, rho_bar, count, np.minimum(MIN_KEPT, usable))
    floor_count = np.maximum(3, np.minimum(MIN_KEPT, usable))
    q = L + np.array([0, 0, 1], np.float32)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    for _ in range(DROPS):                         # model-based highlights: the half vector
        b, hat, _, ok = fit(L, kept, g)
        alb = np.linalg.norm(b, axis=-1) + 1e-30
        omh = 1 - hat
        brighter = (g - predict(b, L)) / np.maximum(omh, MIN_OMH)
        c = predict(b, q) / alb[:, None]
        c = np.where(kept & ok[:, None] & (omh >= MIN_OMH) &
                     (brighter > CONE_MIN_FRACTION * alb[:, None]) & (c > CONE_COS), c, -2)
        j = c.argmax(1)
        remove_where(L, kept, g, j, (c[rows, j] > -2) & (count - 1 >= floor_count), count)
    for _ in range(REJECTIONS):                    # leave-one-out residuals
        b, hat, _, ok = fit(L, kept, g)
        alb = np.linalg.norm(b, axis=-1) + 1e-30
        pred = predict(b, L)
        omh = 1 - hat
        loo = (g - pred) / np.maximum(omh, MIN_OMH)
        score = np.where(loo > 0, loo / (HI * alb[:, None]), -loo / (LO * alb[:, None]))
        score = np.where(pred <= 0, np.inf, score)
        score = np.where(kept & (omh >= MIN_OMH), score, -1)
        j = score.argmax(1)
        remove_where(L, kept, g, j, ok & (count > floor_count) & (score[rows, j] > 1), count)
    b, _, _, ok = fit(L, kept, g)
    alb = np.linalg.norm(b, axis=-1)
    valid = ok & (alb > 1e-6) & (b[:, 2] >= MIN_NZ * alb)
    n = b / np.where(alb > 0, alb, 1)[:, None]
    behind = valid & (n[:, 2] < 0)                 # project onto the image plane
    n[behind, :2] /= np.linalg.norm(n[behind, :2], axis=-1, keepdims=True)
    n[behind, 2] = 0
    cos = predict(n, L)
    w = np.where(kept & (cos >= MIN_COS), cos, 0)
    ww = (w * w).sum(1)
    valid &= ww > 0
    rho = np.matmul(w[:, None, :], f)[:, 0] / np.where(ww > 0, ww, 1)[:, None]
    sigma = rho @ M.T                                                   # eq. (8)
    n[~valid] = 0
    sigma[~valid] = 0
    return n.astype(np.float32), sigma.astype(np.float32)


def run_stack(a):
    import tifffile
    st = read_stack(a.stack)
    basis = read_columns(a.basis)[:, :3]
    M = solve_matrix(st, basis)
    normals = np.empty((st.h * st.w, 3), np.float32)
    coeffs = np.empty_like(normals)
    t0 = time.perf_counter()
    for lo in range(0, st.h * st.w, CHUNK):
        hi = min(lo + CHUNK, st.h * st.w)
        normals[lo:hi], coeffs[lo:hi] = pass_block(st, M, lo, hi)
    dt = time.perf_counter() - t0
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, arr in (('normals', normals), ('coefficients', coeffs)):
        tmp = out / f'.{name}.tif.tmp'
        tifffile.imwrite(tmp, arr.reshape(st.h, st.w, 3), photometric='rgb')
        tmp.replace(out / f'{name}.tif')  # atomic: a reader never sees half a file
    valid = np.abs(normals).sum(1) > 0
    print(f'numpy pass {st.w}x{st.h}: {dt * 1000:.0f} ms, {st.w * st.h / 1e6 / dt:.2f} MP/s '
          f'(near lights: {st.near}, valid {valid.mean() * 100:.2f} %)')


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--size', default='1000x1000')
    ap.add_argument('--check', default=None)
    ap.add_argument('--stack', default=None, help='manifest stack (TIFF frames) to estimate')
    ap.add_argument('--basis', default=None, help='basis CSV (wavelength_nm, S0, S1, S2)')
    ap.add_argument('--out', default=None, help='where normals.tif, coefficients.tif go')
    a = ap.parse_args()
    if a.stack:
        if not a.basis or not a.out:
            ap.error('--stack needs --basis and --out')
        return run_stack(a)
    M = np.array([[1.2, -0.1, 0.0], [-0.2, 1.1, 0.1], [0.0, -0.3, 1.3]], np.float32)
    if a.check:
        frames, white, dark, L = synthesise(256, 256)
        n, _, _ = estimate(frames, white, dark, L, M)
        cpp = np.fromfile(a.check + '/cpp_normals.f32', np.float32).reshape(-1, 2)
        cz = np.sqrt(np.maximum(0, 1 - (cpp ** 2).sum(-1)))
        c3 = np.concatenate([cpp, cz[:, None]], -1)
        ang = np.degrees(np.arccos(np.clip((c3 * n).sum(-1), -1, 1)))
        print(f'numpy vs C++ normals (256x256): mean {ang.mean():.4f} deg, max {ang.max():.4f} deg')
    w, h = (int(v) for v in a.size.split('x'))
    frames, white, dark, L = synthesise(w, h)
    t0 = time.perf_counter()
    estimate(frames, white, dark, L, M)
    dt = time.perf_counter() - t0
    print(f'numpy pass {w}x{h}: {dt * 1000:.0f} ms, {w * h / 1e6 / dt:.2f} MP/s')


if __name__ == '__main__':
    sys.exit(main())
