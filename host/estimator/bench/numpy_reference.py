#!/usr/bin/python3
"""Plain numpy implementation of the estimator's photometric pass (flat-field eq. 6, the
robust selection, least-squares normals eq. 4, reflectance LS average and sigma = M rho'),
for the speed comparison of issue item 9.  It synthesises the same stack as
estimator_bench.cpp (same formulas, same hash noise) and, with --check DIR, compares its
normals with the C++ ones dumped by `impasto_estimator_bench --dump DIR` (256 x 256).

Simplifications against the C++ pass (stated so the ratio is read fairly): no re-admission
loop (it never triggers on this stack: all 9 lamps light every pixel), a removal that breaks
the min-kept / condition bound is skipped instead of trying the next candidate, and the
bounded reflectance solve is not applied.

    python3 numpy_reference.py [--size WxH] [--check DIR]
"""
import argparse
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--size', default='1000x1000')
    ap.add_argument('--check', default=None)
    a = ap.parse_args()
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
