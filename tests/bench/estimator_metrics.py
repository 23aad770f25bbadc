"""What the estimator and DiLiGenT cases share: the method variants offered by
`impasto reconstruct`, its timing rows, `impasto evaluate`'s JSON mapped to the report's
metric names, and the numpy peer (host/estimator/bench/numpy_reference.py, by "normals").
"""
import re

import benchlib as bl

# (name, reconstruct arguments, flags that must appear in `reconstruct --help`).  The
# paper's rule, plain least squares, the default, and each improvement of the default on
# its own (METHOD.md "What measurement has already shown").
CANDIDATES = [
    ("none (least squares)", ["--method", "none"], ["--method"]),
    ("paper (w1=1.2,w2=0.1)", ["--method", "paper"], ["--method"]),
    ("robust (default)", ["--method", "robust"], ["--method"]),
    ("robust +luminance", ["--method", "robust", "--luminance"], ["--luminance"]),
    ("robust +refine-specular", ["--method", "robust", "--refine-specular"],
     ["--refine-specular"]),
]


def variants(rec_help):
    out = []
    for name, args, needs in CANDIDATES:
        if all(flag in rec_help for flag in needs):
            out.append((name, list(args)))
    return out


def slug(name):
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def add_time_rows(case, dataset, method, size, noise, mp, run, report_path):
    """Wall time, s/MP, peak memory, and every stage timing of --report (ms -> s/MP)."""
    case.add(dataset, method, size, noise, "wall_s", run.wall_s, "s")
    case.add(dataset, method, size, noise, "s_per_MP", run.wall_s / mp, "s/MP")
    if run.max_rss_mib is not None:
        case.add(dataset, method, size, noise, "peak_rss_MiB", run.max_rss_mib, "MiB")
    rep = bl.load_json(report_path) or {}
    timings = rep.get("timings_ms") or rep.get("report", {}).get("timings_ms") or {}
    for stage, ms in timings.items():
        if isinstance(ms, (int, float)):
            stage = re.sub(r"_ms$", "", stage)
            case.add(dataset, method, size, noise, f"stage_{stage}_s_per_MP", ms / 1e3 / mp,
                     "s/MP")
            if stage == "photometric_pass" and ms > 0:
                # The per-pixel pass alone (flat-field, selection, normals, reflectance).
                case.add(dataset, method, size, noise, "pass_MP_per_s", mp / (ms / 1e3), "MP/s")


# evaluate JSON key (flattened, lower case) -> (report metric, unit).  Matched by regex so
# small renames in the evaluator do not lose a column.
EVAL_MAP = [
    (r"normal.*\bmean\b", "normal_mean_deg", "deg"),
    (r"normal.*\bmedian\b", "normal_median_deg", "deg"),
    (r"normal.*\bp95\b", "normal_p95_deg", "deg"),
    (r"normal.*\bflagged\b", "flagged_fraction", "1"),
    (r"projection rmse", "spectral_rmse_3basis_floor", "refl"),
    (r"spectr.*\brmse\b", "spectral_rmse", "refl"),
    # ΔE00 under the three viewing illuminants of the issue (`evaluate`'s spectral.mean_de00_*)
    # and under the capture lamp (A for the simulator's default; an older evaluate reports
    # only "capture", which then stands for A).
    (r"de00.*\bd65\b|\bd65\b.*de00", "de00_D65", "dE00"),
    (r"de00.*\bfl11\b|\bfl11\b.*de00", "de00_FL11", "dE00"),
    (r"de00 a$", "de00_A", "dE00"),
    (r"de00 capture$", "de00_capture", "dE00"),
    (r"gamma relative error", "gamma_rel_err", "1"),
    (r"beta relative error", "beta_rel_err", "1"),
]


def map_eval(flat):
    """Flattened evaluate JSON -> {metric: (value, unit)}; the first key matching wins."""
    out = {}
    for key, v in sorted(flat.items()):
        k = re.sub(r"[._]", " ", key.lower())
        for pattern, metric, unit in EVAL_MAP:
            if metric not in out and re.search(pattern, k):
                # Signed relative errors of γ and β are reported as magnitudes.
                out[metric] = (abs(v) if metric.endswith("rel_err") else v, unit)
                break
    if "de00_A" not in out and "de00_capture" in out:
        out["de00_A"] = out.pop("de00_capture")
    out.pop("de00_capture", None)  # the same number as de00_A on these stacks (lamp = A)
    return out


def evaluate(env, eval_help, archive, truth_of, out_dir, extra=None):
    """Runs `impasto evaluate ARCHIVE --truth T [--json F]`; returns {metric: (value, unit)}
    or None.  `truth_of`: the stack directory (its truth/ is used) or a truth path."""
    truth = truth_of / "truth" if (truth_of / "truth").is_dir() else truth_of
    js = out_dir / "evaluate.json"
    cmd = [env.impasto, "evaluate", archive, "--truth", truth] + (extra or [])
    if "--json" in eval_help:
        cmd += ["--json", js]
    r = bl.run_timed(cmd, out_dir / "evaluate.log")
    if not r.ok():
        return None
    doc = bl.load_json(js) if js.exists() else None
    if doc is None:
        text = r.stdout
        i = text.find("{")
        import json
        try:
            doc = json.loads(text[i:]) if i >= 0 else None
        except ValueError:
            doc = None
    if doc is None:
        return None
    return map_eval(bl.flatten(doc))


def write_sentences(case, grid):
    """Plain sentences from the measured rows: where robust beats the paper and where the
    project loses (issue item 4)."""
    for (w, h), noise in grid:
        size = f"{w}x{h}"
        get = lambda m, metric: case.value("virtual", m, metric, size, noise)  # noqa: E731
        rob, pap, non = (get(m, "normal_mean_deg") for m in
                         ("robust (default)", "paper (w1=1.2,w2=0.1)", "none (least squares)"))
        if rob is not None and pap is not None:
            case.say(f"- {size} noise={noise}: normal mean error robust {bl.fmt(rob)}° vs paper "
                     f"{bl.fmt(pap)}° vs least squares {bl.fmt(non)}°.")
        t_rob = get("robust (default)", "s_per_MP")
        if t_rob:
            case.say(f"  end to end (read, estimate, specular fit, write EXR): "
                     f"{t_rob:.2f} s/MP = {1 / t_rob:.2f} MP/s for the default.")


def google_bench_rows(case, exe, out_json, log, dataset, quick, extra=()):
    """Runs a Google Benchmark binary (JSON out) and adds one MP_per_s row per benchmark:
    from a counter named like MP/s or MPix/s, else items_per_second (pixels) / 1e6."""
    args = [exe, "--benchmark_format=json", f"--benchmark_out={out_json}",
            "--benchmark_out_format=json"]
    if quick:
        args.append("--benchmark_min_time=0.2")
    args += list(extra)
    r = bl.run_timed(args, log, timeout_s=1800)
    doc = bl.load_json(out_json) if r.ok() else None
    if doc is None:
        case.skip(f"{exe.name}: {r.why()}")
        return 0
    n = 0
    for b in doc.get("benchmarks", []):
        if b.get("run_type") == "aggregate":
            continue
        mps = next((v for k, v in b.items() if re.fullmatch(r"MP(ix)?(/|_per_)s", k)), None)
        if mps is None and "items_per_second" in b:
            mps = b["items_per_second"] / 1e6
        if mps is None:
            continue
        case.add(dataset, b.get("name", "?"), "-", "-", "MP_per_s", mps, "MP/s")
        n += 1
    return n
