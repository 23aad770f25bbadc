#!/usr/bin/env python3
"""Case "renderer": the fast path (linear operators) against the brute-force 61-sample
spectral path (METHOD.md §6): output megapixels per second from render's Google Benchmark
(host/render/render_bench.cpp, built as render_bench), wall time of `impasto render` at 4K,
and the fast path's relative error against the spectral path on the same archive (oiiotool
--diff: RMS difference / RMS of the spectral image, in linear XYZ).
"""
import pathlib
import re
import shutil
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import benchlib as bl  # noqa: E402

TARGET_MP_PER_S = 100.0  # the target for the fast path


def google_bench(env, case):
    exe = None
    for cand in (env.build / "bin" / "render_bench", env.build / "bench" / "render_bench"):
        if cand.exists():
            exe = cand
    if exe is None:
        case.skip("render_bench (host/render/render_bench.cpp) is not built")
        return
    case.progress("render_bench (Google Benchmark)")
    js = env.raw / "render_bench.json"
    args = [exe, "--benchmark_format=json", f"--benchmark_out={js}",
            "--benchmark_out_format=json"]
    if env.quick:
        args.append("--benchmark_min_time=0.2")
    r = bl.run_timed(args, env.raw / "render_bench.log", timeout_s=900)
    doc = bl.load_json(js) if r.ok() else None
    if doc is None:
        case.skip(f"render_bench: {r.why()}")
        return
    for b in doc.get("benchmarks", []):
        name = b.get("name", "")
        path = "fast path" if "Fast" in name else "spectral path" if "Spectral" in name else name
        view = "perspective" if "Perspective" in name else "ortho"
        view += ", 1 core" if "OneCore" in name else ", all cores"
        size = "3840x2160" if "4k" in name else "1920x1080" if "Hd" in name else "?"
        mps = b.get("MPix/s")
        if mps is None:
            continue
        # render_bench has several variants per path and view (reused lighting, per-pixel
        # lighting, 8-bit sRGB out, 9 lamps): the benchmark's own name keeps them apart.
        method = f"{path} ({view}): {name.split('/')[0].removeprefix('BM_')}"
        case.add("render_bench", method, size, "-", "MP_per_s", mps, "MP/s")
        case.add("render_bench", method, size, "-", "s_per_MP", 1.0 / mps, "s/MP")


def find_archive(env):
    """An archive the estimator case reconstructed (the default method, largest quick size)."""
    est = env.raw / "estimator"
    if not est.is_dir():
        return None
    cands = sorted(est.glob("*robust_default*/painting.exr"), key=lambda p: p.stat().st_size)
    return cands[-1] if cands else None


def _rms(args):
    """RMS over all pixels and channels of the image oiiotool makes from `args`:
    --printstats gives per-channel mean and standard deviation, and RMS² = mean² + sd²."""
    s = subprocess.run(["oiiotool"] + [str(x) for x in args] + ["--printstats"],
                       capture_output=True, text=True)
    avg = re.search(r"Stats Avg:\s*([^\n(]+)", s.stdout)
    sd = re.search(r"Stats StdDev:\s*([^\n(]+)", s.stdout)
    if not avg or not sd:
        return None
    av = [float(x) for x in avg.group(1).split()]
    sv = [float(x) for x in sd.group(1).split()]
    return (sum(x * x + y * y for x, y in zip(av, sv)) / len(av)) ** 0.5


def diff_rel(a, b):
    """RMS(a − b) / RMS(b) over all pixels and channels (linear XYZ)."""
    # --printstats prints 6 decimals: the difference is scaled by 1e6 before it is measured.
    num, den = _rms([a, b, "--sub", "--mulc", "1e6"]), _rms([b])
    if num is None or not den:
        return None
    return num / 1e6 / den


def cli_render(env, case):
    help_ = bl.help_text([env.impasto, "render"])
    if not help_:
        case.skip("`impasto render` is not built")
        return
    archive = find_archive(env)
    if archive is None:
        case.skip("no archive from the estimator case to render (impasto reconstruct missing?)")
        return
    raw = env.raw / "renderer"
    raw.mkdir(parents=True, exist_ok=True)
    size = "1920x1080" if env.quick else "3840x2160"
    w, h = (int(x) for x in size.split("x"))
    mp = w * h / 1e6
    outs = {}
    for path in ("fast", "spectral"):
        case.progress(f"impasto render --path {path} --size {size}")
        out = raw / f"{path}.exr"
        r = bl.run_timed([env.impasto, "render", archive, "-o", out, "--path", path, "--size",
                          size, "--space", "xyz", "--illuminant", "D65", "--light",
                          "az=135,el=45"], raw / f"render_{path}.log")
        if not r.ok():
            case.skip(f"impasto render --path {path}: {r.why()}")
            continue
        outs[path] = out
        method = f"{path} path (impasto render)"
        case.add("cli_render", method, size, "-", "s_per_MP", r.wall_s / mp, "s/MP")
        case.add("cli_render", method, size, "-", "MP_per_s", mp / r.wall_s, "MP/s")
        if r.max_rss_mib:
            case.add("cli_render", method, size, "-", "peak_rss_MiB", r.max_rss_mib, "MiB")
    if len(outs) == 2 and shutil.which("oiiotool"):
        rel = diff_rel(outs["fast"], outs["spectral"])
        if rel is None:
            case.skip("oiiotool --diff gave no RMS figure")
        else:
            case.add("cli_render", "fast path (impasto render)", size, "-", "rel_error", rel,
                     "1")
            case.add("cli_render", "spectral path (impasto render)", size, "-", "rel_error",
                     0.0, "1")
            case.say(f"- fast vs spectral path on {archive.parent.name} at {size}: relative RMS "
                     f"difference {rel:.2e} (spectral path is the reference, rel_error 0).")


def summary(env, case):
    def best(prefix):
        rs = [(float(r[6]), r[2]) for r in case.rows if r[5] == "MP_per_s" and
              r[1] == "render_bench" and r[2].startswith(prefix)]
        return max(rs) if rs else None
    fast, spec = best("fast path (ortho, all cores)"), best("spectral path (ortho, all cores)")
    if fast:
        met = "met" if fast[0] >= TARGET_MP_PER_S else "NOT met"
        case.say(f"- fast path {fast[0]:.0f} MP/s at 4K, best variant {fast[1]} (target ≥ "
                 f"{TARGET_MP_PER_S:.0f}: {met})" + (
                     f", {fast[0] / spec[0]:.0f}× the spectral path's {spec[0]:.1f} MP/s."
                     if spec else "."))


if __name__ == "__main__":
    bl.run_case("renderer", "Renderer: fast path against brute force", google_bench,
                cli_render, summary)
