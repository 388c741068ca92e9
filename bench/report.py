"""Builds bench/run's markdown table of ratios from bench/out/*.jsonl and criterion's estimates.

    report.py --out bench/out --criterion target/criterion --since EPOCH

Only estimates written after EPOCH (this run) are used; an older or missing one makes its row
"missing". Standard library only.
"""

import argparse
import json
import os
import sys


def load_jsonl(path):
    rows = {}
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                line = line.strip()
                if line.startswith("{"):
                    r = json.loads(line)
                    rows[r["name"]] = r
    return rows


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


class Criterion:
    def __init__(self, root, since):
        self.root, self.since = root, since

    def seconds(self, bench_id):
        path = os.path.join(self.root, bench_id, "new", "estimates.json")
        if not os.path.exists(path) or os.path.getmtime(path) < self.since:
            return None
        est = load_json(path)
        return est["median"]["point_estimate"] / 1e9


def fmt_time(s):
    if s is None:
        return "missing"
    if s >= 10:
        return f"{s:.1f} s"
    if s >= 1:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.3g} ms"
    return f"{s * 1e6:.3g} µs"


def fmt_bytes(b):
    return f"{b / 2**20:.1f} MiB"


class Table:
    def __init__(self):
        self.rows = []
        self.unmet = []

    def add(self, what, measured, baseline, ratio, target=None, ok=None):
        if ok is None:
            status = "info" if target is None else "missing"
        else:
            status = "met" if ok else "**NOT met**"
            if not ok:
                self.unmet.append(what)
        self.rows.append((what, measured, baseline, ratio, target or "—", status))

    def skip(self, what, why):
        self.rows.append((what, f"skipped: {why}", "", "", "", "skipped"))

    def ratio_row(self, what, mine_label, mine, base_label, base, target_x=None, faster=True,
                  mine_cpu=None, base_cpu=None):
        """`base / mine` ("× faster") when `faster`, else `mine / base`; the target is a minimum
        for faster rows and a maximum otherwise. With CPU times on both sides (one-core rows)
        the ratio is judged on them, and the wall-time ratio is shown beside it."""
        target = None if target_x is None else f"{'≥' if faster else '≤'} {target_x}×"
        use_cpu = mine_cpu is not None and base_cpu is not None
        measured = f"{mine_label} {fmt_time(mine)}" + (f" (cpu {fmt_time(mine_cpu)})" if use_cpu else "")
        baseline = f"{base_label} {fmt_time(base)}" + (f" (cpu {fmt_time(base_cpu)})" if use_cpu else "")
        if mine is None or base is None:
            self.add(what, measured, baseline, "missing", target, None)
            return

        def ratio(m, b):
            return b / m if faster else m / b

        how = f"{base_label}/{mine_label}" if faster else f"{mine_label}/{base_label}"
        if use_cpu:
            r = ratio(mine_cpu, base_cpu)
            text = f"{r:.2f}× cpu, {ratio(mine, base):.2f}× wall ({how})"
        else:
            r = ratio(mine, base)
            text = f"{r:.2f}× ({how})"
        ok = None if target_x is None else (r >= target_x if faster else r <= target_x)
        self.add(what, measured, baseline, text, target, ok)

    def markdown(self):
        head = ("what", "measured", "baseline", "ratio", "target", "status")
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in self.rows:
            lines.append("| " + " | ".join(str(c) for c in r) + " |")
        return "\n".join(lines)


def rss_row(t, what, rss, target):
    """The server's peak RSS (VmHWM after the first large request on a fresh server) per body
    byte, against `target` (times the body)."""
    if not rss:
        return
    r = rss["hwm_after"] / rss["body_bytes"]
    t.add(what, f"VmHWM {fmt_bytes(rss['hwm_after'])} (idle {fmt_bytes(rss['hwm_before'])})",
          f"body {fmt_bytes(rss['body_bytes'])}", f"{r:.2f}×", f"≤ {target}×", r <= target)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--criterion", required=True)
    ap.add_argument("--since", type=float, default=0)
    args = ap.parse_args()
    k = load_jsonl(os.path.join(args.out, "kernels.jsonl"))
    e = load_jsonl(os.path.join(args.out, "e2e.jsonl"))
    s = load_jsonl(os.path.join(args.out, "small.jsonl"))
    start = load_json(os.path.join(args.out, "meta_start.json"))
    end = load_json(os.path.join(args.out, "meta_end.json"))
    c = Criterion(args.criterion, args.since)
    t = Table()

    def ks(name):
        return k.get(name, {}).get("seconds")

    def kc(name):
        return k.get(name, {}).get("cpu_seconds")

    def one_core(what, rust_id, base_label, base_name, target_x=None):
        t.ratio_row(what, "rust", c.seconds(rust_id), base_label, ks(base_name), target_x,
                    mine_cpu=c.seconds(f"cpu_{rust_id}"), base_cpu=kc(base_name))

    # --- kernels, one core --------------------------------------------------------------------
    for metric in ["geodesic", "quaternion_difference", "quaternion_angle", "quaternion_inner", "frobenius"]:
        one_core(f"{metric} 1e6 pairs, 1 core", f"kernel_{metric}_1e6", "numpy-accurate",
                 f"numpy_{metric}_1e6", 5)
    one_core("geodesic 1e6 pairs, 1 core, vs scipy", "kernel_geodesic_1e6", "scipy inv()*magnitude()",
             "scipy_geodesic_1e6")
    one_core("euler (Φ1, ZYX) 1e6 pairs, 1 core", "kernel_euler_1e6", "scipy as_euler+numpy",
             "scipy_euler_1e6", 5)
    one_core("all six metrics 1e6 pairs, 1 core", "kernel_all_1e6", "numpy-accurate+scipy as_euler",
             "numpy_all_1e6", 5)
    t.ratio_row(f"geodesic 1e6 pairs, batch path ({start.get('nproc', '?')} cores, incl. normalising)", "rust",
                c.seconds("batch_geodesic_1e6"), "numpy-accurate 1 core", ks("numpy_geodesic_1e6"))
    t.ratio_row(f"all metrics 1e6 pairs, batch path ({start.get('nproc', '?')} cores)", "rust",
                c.seconds("batch_all_1e6"), "numpy-accurate 1 core", ks("numpy_all_1e6"))
    one_core("weighted fit of 1e6 points, 1 core (kernel target)", "fit_points_1e6", "numpy weighted Kabsch",
             "numpy_fit_points_1e6", 5)
    one_core("fit batch 1e5 × 10 points, 1 core", "fit_batch_1e5x10", "numpy batched Kabsch",
             "numpy_fit_batch_1e5x10", 5)
    av = k.get("scipy_align_vectors_1e5x10", {})
    one_core(f"fit batch 1e5 × 10 points, 1 core, vs scipy (loop timed on {av.get('scaled_from', '?')}, scaled)",
             "fit_batch_1e5x10", "scipy align_vectors loop", "scipy_align_vectors_1e5x10", 200)
    t.ratio_row(f"fit batch 1e5 × 10 points, rayon ({start.get('nproc', '?')} cores)", "rust",
                c.seconds("fit_batch_1e5x10_par"), "numpy batched Kabsch 1 core", ks("numpy_fit_batch_1e5x10"))
    cv = k.get("cv2_essential_1e5", {})
    if cv.get("skipped"):
        t.skip("essential decomposition 1e5, 1 core", cv["skipped"])
    else:
        one_core(f"essential decomposition 1e5, 1 core (cv2 timed on {cv.get('scaled_from', '?')}, scaled)",
                 "essential_1e5", "cv2.decomposeEssentialMat loop", "cv2_essential_1e5", 10)

    # --- end to end ---------------------------------------------------------------------------
    g = e.get("e2e_geodesic_1e6")
    if g:
        t.ratio_row("e2e geodesic 1e6 pairs: total / parse floor", "total", g["seconds"], "parse floor",
                    g["parse_floor_s"], 1.5, faster=False)
        if g.get("server_cpu_s") and g.get("parse_floor_cpu_s"):
            t.ratio_row("e2e geodesic 1e6 pairs: server CPU (all threads) / parse floor CPU", "server cpu",
                        g["server_cpu_s"], "parse floor cpu", g["parse_floor_cpu_s"], faster=False)
        t.ratio_row("e2e geodesic 1e6 pairs vs scipy on parsed arrays", "total", g["seconds"], "scipy",
                    g["scipy_s"])
    else:
        t.skip("e2e geodesic 1e6 pairs", "no result (see bench/out/e2e.jsonl)")
    rss_row(t, "peak RSS / body size, 1e6-pair geodesic, fresh server", e.get("rss_geodesic_1e6"), 3)
    a = e.get("e2e_all_1e6")
    if a:
        t.ratio_row("e2e all metrics 1e6 pairs (euler ZYX): total / parse floor", "total", a["seconds"],
                    "parse floor", a["parse_floor_s"], faster=False)
        t.ratio_row("e2e all metrics 1e6 pairs vs scipy/numpy on parsed arrays", "total", a["seconds"],
                    "scipy/numpy", a["scipy_s"])
    f = e.get("e2e_fit_1e5x10")
    if f is None or f.get("skipped"):
        t.skip("e2e fit batch 1e5 × 10 points", (f or {}).get("skipped", "no result"))
    else:
        t.ratio_row("e2e fit batch 1e5 × 10: total / parse floor", "total", f["seconds"],
                    "parse floor", f["parse_floor_s"], faster=False)
        t.ratio_row("e2e fit batch 1e5 × 10 vs numpy batched Kabsch", "total", f["seconds"], "numpy",
                    f["numpy_batched_s"])
        t.ratio_row("e2e fit batch 1e5 × 10 vs scipy align_vectors loop (scaled)", "total", f["seconds"], "scipy",
                    f["scipy_s"])
    es = e.get("e2e_essential_1e5")
    if es is None or es.get("skipped"):
        t.skip("e2e essential batch 1e5", (es or {}).get("skipped", "no result"))
    else:
        t.ratio_row("e2e essential batch 1e5: total / parse floor", "total", es["seconds"],
                    "parse floor", es["parse_floor_s"], faster=False)
        if es.get("cv2_s"):
            t.ratio_row("e2e essential batch 1e5 vs cv2 loop (scaled)", "total", es["seconds"], "cv2", es["cv2_s"])

    # --- binary arrays (NPY in, NPZ out) -------------------------------------------------------
    b = load_jsonl(os.path.join(args.out, "binary.jsonl"))
    g = b.get("npy_geodesic_1e6")
    if g is None or g.get("skipped"):
        t.skip("NPY geodesic 1e6 pairs", (g or {}).get("skipped", "no result (see bench/out/binary.jsonl)"))
    else:
        t.ratio_row("NPY parts + NPZ answer, geodesic 1e6 pairs: total / JSON parse floor", "total",
                    g["seconds"], "JSON parse floor", g["parse_floor_s"], 0.15, faster=False)
        t.ratio_row("NPY parts + NPZ answer, geodesic 1e6 pairs: total / accurate numpy on the client",
                    "total", g["seconds"], "numpy 1 thread", g["numpy_s"], 0.5, faster=False)
    rss_row(t, "peak RSS / body size, 1e6-pair geodesic as NPY, fresh server", b.get("rss_npy_geodesic_1e6"), 2)
    f = b.get("npy_fit_1e5x10")
    if f:
        t.ratio_row("fit batch 1e5 × 10 points: NPY (P, N, 3) vs its JSON form, end to end", "NPY",
                    f["npy_seconds"], "JSON", f["json_seconds"], 5)
    es = b.get("npy_essential_1e5")
    if es:
        t.ratio_row("essential batch 1e5: NPY (P, 3, 3) vs its JSON form, end to end", "NPY",
                    es["npy_seconds"], "JSON", es["json_seconds"])

    # --- rotation means ---------------------------------------------------------------------
    mm = load_jsonl(os.path.join(args.out, "means.jsonl"))
    big, sets = mm.get("e2e_mean_1e5", {}), mm.get("e2e_mean_loop_1e4x10", {})
    t.ratio_row(f"Rotation means: chordal mean of 1e5 rotations in process, rotation_mean ({start.get('nproc', '?')} cores from 65,536 rotations)",
                "rust", c.seconds("mean_chordal_1e5"), "scipy Rotation.mean", big.get("scipy_s"), 5)
    t.ratio_row("Rotation means: 1e4 sets of 10 in process, rotation_means (what a list request calls), 1 core", "rust",
                c.seconds("mean_sets_1e4x10"), "scipy Rotation.mean loop", sets.get("scipy_s"), 100,
                mine_cpu=c.seconds("cpu_mean_sets_1e4x10"), base_cpu=sets.get("scipy_cpu_s"))
    t.ratio_row(f"Rotation means: 1e4 sets of 10 in process with the default spread, runs of 64 sets on rayon ({start.get('nproc', '?')} cores)",
                "rust", c.seconds("mean_sets_1e4x10_par"), "scipy Rotation.mean loop 1 core", sets.get("scipy_s"))
    # The same two targets timed side by side: scipy and Rust within seconds of each other, in
    # interleaved rounds (bench/means_side_by_side.py), best of N on each side per round.
    sbs = load_jsonl(os.path.join(args.out, "means_side.jsonl")).get("side_by_side")
    if sbs is None:
        t.skip("Rotation means side by side", "no result (see bench/out/means_side.jsonl)")
    else:
        med = sbs["median_s"]
        for what, key, mine, base, target in (
            (f"Rotation means side by side ({sbs['rounds']} interleaved rounds): chordal mean of 1e5 rotations, "
             f"rotation_mean ({start.get('nproc', '?')} cores) vs Rotation.mean, best wall time each",
             "ratio_large", f"rust {fmt_time(med['rust_large_s'])}", f"scipy {fmt_time(med['scipy_large_s'])}", 5),
            (f"Rotation means side by side ({sbs['rounds']} interleaved rounds): 1e4 sets of 10, one rotation_means "
             "call vs a Rotation.mean loop, 1 core, best thread CPU time each",
             "ratio_sets_cpu", f"rust cpu {fmt_time(med['rust_sets_cpu_s'])}",
             f"scipy cpu {fmt_time(med['scipy_loop_cpu_s'])}", 100),
        ):
            r = sbs[key]
            t.add(what, f"{mine} (median of rounds)", base,
                  f"median {r['median']:.2f}× (rounds {r['min']:.2f}–{r['max']:.2f}×)",
                  f"≥ {target}×", r["median"] >= target)
    for name, what in (
        ("e2e_mean_1e5", "Rotation means: e2e chordal mean of 1e5 rotations vs scipy Rotation.mean"),
        ("e2e_mean_loop_1e4x10", "Rotation means: e2e list of 1e4 sets of 10 vs a scipy Rotation.mean loop"),
        ("npy_mean_1e5", "Rotation means: e2e NPY part + NPZ answer, chordal mean of 1e5 rotations vs scipy"),
        ("npy_mean_loop_1e4x10", "Rotation means: e2e NPY (1e4, 10, 4) + NPZ answer vs a scipy Rotation.mean loop"),
    ):
        r = mm.get(name)
        if r is None or r.get("skipped"):
            t.skip(what, (r or {}).get("skipped", "no result (see bench/out/means.jsonl)"))
        else:
            t.ratio_row(what, "service", r["seconds"], "scipy", r["scipy_s"], faster=False)

    # --- small requests -----------------------------------------------------------------------
    if s.get("small", {}).get("skipped"):
        t.skip("one-pair requests", s["small"]["skipped"])
    for conns in (1, 16, 64):
        r = s.get(f"small_c{conns}")
        if not r:
            continue
        d, h = r["distances"], r["healthz"]
        ratio = d["rps"] / h["rps"]
        errs = sum(d[x] for x in ("errors_connect", "errors_read", "errors_write", "errors_status", "errors_timeout"))
        err_note = f", {errs} errors" if errs else ""
        target = "≥ 0.5" if conns == 64 else None
        dc, hc = d.get("server_cpu_us_per_request"), h.get("server_cpu_us_per_request")
        cpu_note = (f"; server cpu/request {dc:.0f} µs vs {hc:.0f} µs → {hc / dc:.2f}"
                    if dc and hc else "")
        t.add(f"one-pair @{conns} conns: distances / healthz throughput (best of {r.get('rounds', 1)} alternating)",
              f"distances {d['rps']:.0f} req/s{err_note}", f"healthz {h['rps']:.0f} req/s",
              f"{ratio:.2f}{cpu_note}", target, (ratio >= 0.5 and errs == 0) if target else None)
        p99 = d["p99_us"] / 1e3
        t.add(f"one-pair @{conns} conns: latency p50 / p99",
              f"distances {d['p50_us'] / 1e3:.2f} / {p99:.2f} ms", f"healthz {h['p50_us'] / 1e3:.2f} / {h['p99_us'] / 1e3:.2f} ms",
              f"{d['p99_us'] / max(h['p99_us'], 1):.2f} (p99 ratio)", "p99 < 5 ms" if conns == 64 else None,
              (p99 < 5) if conns == 64 else None)

    # --- trajectories ---------------------------------------------------------------------
    tr = load_jsonl(os.path.join(args.out, "trajectory.jsonl"))
    if tr.get("trajectories", {}).get("skipped"):
        t.skip("trajectories", tr["trajectories"]["skipped"])
    sd, ed = tr.get("traj_fr2_desk"), tr.get("evo_fr2_desk")
    if not sd or sd.get("skipped"):
        t.skip("fr2/desk APE + RPE", (sd or {}).get("skipped", "no result"))
    elif not ed or ed.get("skipped"):
        t.skip("fr2/desk APE + RPE vs evo", (ed or {}).get("skipped", "no evo result"))
    else:
        t.ratio_row("fr2/desk APE se3 (translation, angle) + RPE 1 frame: service (HTTP, parses the text) vs evo read + evaluate",
                    "service", sd["seconds"], "evo", ed["seconds"] + ed["read_seconds"])
        t.ratio_row("fr2/desk APE se3 + RPE 1 frame: service vs evo evaluation alone (files already read)",
                    "service", sd["seconds"], "evo", ed["seconds"])
    sy, ey = tr.get("traj_synthetic_1e6"), tr.get("evo_synthetic_1e6")
    if not sy or sy.get("skipped"):
        t.skip("synthetic 1e6-pose APE", (sy or {}).get("skipped", "no result"))
    elif ey and not ey.get("skipped"):
        t.ratio_row(f"synthetic {sy['poses']}-pose APE se3 (translation, angle): service vs evo read + evaluate",
                    "service", sy["seconds"], "evo", ey["seconds"])
    else:
        t.add(f"synthetic {sy['poses']}-pose APE se3 (translation, angle)",
              f"service {fmt_time(sy['seconds'])} ({sy['microseconds_per_pose']:.2f} µs/pose, body {fmt_bytes(sy['body_bytes'])})",
              "evo: " + (ey or {}).get("skipped", "not run"), "", None, None)

    # --- print --------------------------------------------------------------------------------
    out = []
    out.append("# rotation-service benchmark: ratios from one run on one machine\n")
    out.append(f"- date: {start.get('date', '?')}; git {start.get('git', '?')}; {start.get('nproc', '?')} CPUs, "
               f"{start.get('cpu', '?')}; kernel {start.get('kernel', '?')}")
    la0, la1 = start.get("loadavg"), end.get("loadavg")
    if la0:
        out.append(f"- load average at start {la0[0]:.2f}, at end {la1[0]:.2f}" if la1 else
                   f"- load average at start {la0[0]:.2f}")
    env = k.get("environment", {})
    if env:
        pools = [f"{p.get('internal_api')} {p.get('version')} {p.get('architecture')} ({os.path.basename(p.get('filepath', ''))})"
                 for p in env.get("threadpools", [])]
        out.append(f"- numpy {env.get('numpy')}, scipy {env.get('scipy')}, cv2 {env.get('cv2') or 'not installed'}; "
                   f"BLAS per threadpoolctl: {'; '.join(pools) or 'none'}; limited to 1 thread for the baselines; "
                   f"OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE unset for them")
    chk = k.get("check_geodesic_numpy_vs_scipy")
    if chk:
        out.append(f"- numpy-accurate vs scipy geodesic, max |Δ| = {chk['max_abs_diff']:.1e} rad")
    chk = e.get("check_e2e_geodesic_vs_numpy")
    if chk:
        out.append(f"- service vs numpy-accurate geodesic on the e2e data, max |Δ| = {chk['max_abs_diff']:.1e} rad")
    out.append("- times are best of N (numpy, e2e) or criterion medians; 1 core = one thread, the batch path "
               "and the server use every core. One-core rows show wall time and the thread's CPU time "
               "(CLOCK_THREAD_CPUTIME_ID: Rust via clock_gettime, Python time.thread_time) and are judged on CPU time, "
               "which other tenants of the machine barely move; e2e rows are wall time, with the parse "
               "floor run just before each request")
    out.append("")
    out.append(t.markdown())
    out.append("")
    for name in ("e2e_geodesic_1e6", "e2e_all_1e6", "e2e_fit_1e5x10", "e2e_essential_1e5"):
        r = e.get(name)
        if r and not r.get("skipped"):
            out.append(f"- {name}: body {fmt_bytes(r['body_bytes'])}, response {fmt_bytes(r['response_bytes'])}; "
                       f"client encode {fmt_time(r['client_encode_s'])} and decode "
                       f"{fmt_time(r['client_decode_s']) if r.get('client_decode_s') else '(not decoded)'} "
                       f"(both outside the total); client + loopback alone (a socket sink answering as many bytes) "
                       f"{fmt_time(r['client_loopback_floor_s'])} of the total {fmt_time(r['seconds'])}; "
                       f"parse floor type: {r['parse_floor_type']}")
    out.append("")
    if t.unmet:
        out.append("Not met: " + "; ".join(t.unmet) + ".")
    else:
        out.append("Every target with a measurement was met.")
    print("\n".join(out))


if __name__ == "__main__":
    sys.exit(main())
