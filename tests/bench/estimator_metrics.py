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
    ("robust -residual", ["--method", "robust", "--no-residual-rejection"],
     ["--no-residual-rejection"]),
    ("robust -min-kept", ["--method", "robust", "--no-min-kept"], ["--no-min-kept"]),
    ("robust +w1", ["--method", "robust", "--robust-w1"], ["--robust-w1"]),
    ("robust +specular refine", ["--method", "robust", "--refine-normals"], ["--refine-normals"]),
    ("robust luminance", ["--method", "robust", "--luminance"], ["--luminance"]),
]


def variants(rec_help, lite=False):
    out = []
    for name, args, needs in CANDIDATES:
        if all(flag in rec_help for flag in needs):
            out.append((name, list(args)))
    if lite:  # DiLiGenT: the three methods the issue names, plus what exists
        return out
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
            case.add(dataset, method, size, noise, f"stage_{stage}_s_per_MP", ms / 1e3 / mp,
                     "s/MP")


# evaluate JSON key (flattened, lower case) -> (report metric, unit).  Matched by regex so
# small renames in the evaluator do not lose a column.
EVAL_MAP = [
    (r"normal.*\bmean\b", "normal_mean_deg", "deg"),
    (r"normal.*\bmedian\b", "normal_median_deg", "deg"),
    (r"normal.*\bp95\b", "normal_p95_deg", "deg"),
    (r"normal.*\bflagged\b", "flagged_fraction", "1"),
    (r"projection rmse", "spectral_rmse_3basis_floor", "refl"),
    (r"spectr.*\brmse\b", "spectral_rmse", "refl"),
    (r"de00.*\bd65\b|\bd65\b.*de00", "de00_D65", "dE00"),
    (r"de00.*\bfl11\b|\bfl11\b.*de00", "de00_FL11", "dE00"),
    (r"de00.*\b(a|capture)\b|\ba\b.*de00", "de00_A", "dE00"),
    (r"gamma.*\b(err|error|abs)\b", "gamma_err_rad", "rad"),
    (r"beta.*\b(err|error|rel)\b", "beta_rel_err", "1"),
]


def map_eval(flat):
    """Flattened evaluate JSON -> {metric: (value, unit)}; the first key matching wins."""
    out = {}
    for key, v in flat.items():
        k = re.sub(r"[._]", " ", key.lower())
        for pattern, metric, unit in EVAL_MAP:
            if metric not in out and re.search(pattern, k):
                out[metric] = (v, unit)
                break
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


class NumpyPeer:
    """The plain-numpy photometric stereo + reflectance a researcher would write, owned by
    "normals" (host/estimator/bench/numpy_reference.py); run under BENCH_PY."""

    def __init__(self, env):
        self.env = env
        self.script = env.root / "host" / "estimator" / "bench" / "numpy_reference.py"
        self.available, self.why = True, ""
        if not self.script.exists():
            self.available, self.why = False, ("numpy peer: host/estimator/bench/"
                                               "numpy_reference.py is not in this tree yet")
        elif not env.py_has("numpy"):
            self.available, self.why = False, "numpy peer: BENCH_PY has no numpy (venv failed)"
        self.help = ""
        if self.available:
            self.help = bl.help_text([env.py, self.script])

    def run(self, case, dataset, args, out_dir, size, noise, mp, method="numpy peer"):
        out_dir.mkdir(parents=True, exist_ok=True)
        js = out_dir / "peer.json"
        r = bl.run_timed([self.env.py, self.script] + args + ["--json", js],
                         out_dir / "peer.log")
        if not r.ok():
            case.skip(f"numpy peer on {dataset} {size} {noise}: {r.why()}")
            return None
        doc = bl.load_json(js)
        if doc is None:
            case.skip(f"numpy peer on {dataset} {size}: no JSON in {js}")
            return None
        flat = bl.flatten(doc)
        case.add(dataset, method, size, noise, "wall_s", r.wall_s, "s")
        case.add(dataset, method, size, noise, "s_per_MP", r.wall_s / mp, "s/MP")
        if r.max_rss_mib is not None:
            case.add(dataset, method, size, noise, "peak_rss_MiB", r.max_rss_mib, "MiB")
        for metric, (v, unit) in map_eval(flat).items():
            case.add(dataset, method, size, noise, metric, v, unit)
        for k, v in flat.items():
            if k.lower().startswith(("timings", "time")):
                stage = k.split(".")[-1]
                case.add(dataset, method, size, noise, f"stage_{stage}_s_per_MP",
                         v / 1e3 / mp if k.lower().endswith("ms") or "ms" in k.lower() else v / mp,
                         "s/MP")
        return flat

    def run_sim(self, case, stack, out_dir, size, noise, mp):
        return self.run(case, "virtual", [stack, "--truth", stack / "truth"], out_dir, size,
                        noise, mp)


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
        t_rob, t_peer = get("robust (default)", "s_per_MP"), get("numpy peer", "s_per_MP")
        e_peer = get("numpy peer", "normal_mean_deg")
        if t_rob and t_peer:
            verdict = ("at equal or lower error" if e_peer is None or rob is None or
                       rob <= e_peer + 1e-9 else "but with HIGHER normal error than numpy")
            case.say(f"  speed vs numpy peer: {t_peer / t_rob:.1f}× faster (end to end, incl. "
                     f"I/O) {verdict} (numpy {bl.fmt(e_peer)}°).")
            case.add("virtual", "robust (default)", size, noise, "speedup_vs_numpy",
                     t_peer / t_rob, "x")
