#!/usr/bin/env python3
"""The peer benchmark: voltrace against Mitsuba 3 (llvm_ad_rgb, scalar_rgb) on
the scenes of scenes/peer/, alternating runs, against a shared reference.

Run through benches/peer/run.sh (which installs Mitsuba, builds voltrace and
writes the scene assets); see benches/peer/README.md for what is measured and
how each Mitsuba scene maps to ours.
"""
import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))
import compare  # noqa: E402

SCENES = ["fog", "smoke", "thick", "mesh"]
RENDERERS = ["voltrace", "llvm_ad_rgb", "scalar_rgb"]
# rr_depth that switches Russian roulette off in both renderers (--rr off).
NO_RR = 1_000_000

MODES = {
    # spp per renderer per run, repeats, reference spp, single-scattering check
    "quick": dict(repeats=2, spp={"voltrace": 8, "llvm_ad_rgb": 8, "scalar_rgb": 2},
                  ref_spp=128, depth_spp=16, depth_checks=[1]),
    "full": dict(repeats=5, spp={"voltrace": 64, "llvm_ad_rgb": 64, "scalar_rgb": 16},
                 ref_spp=4096, depth_spp=64, depth_checks=[1, 3]),
}


def child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(cmd, env=None, log=None):
    """Runs cmd; returns (stdout + stderr, wall s, cpu s of the child)."""
    c0, t0 = child_cpu(), time.perf_counter()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall, cpu = time.perf_counter() - t0, child_cpu() - c0
    if log:
        with open(log, "a") as f:
            f.write("$ " + " ".join(map(str, cmd)) + "\n" + p.stdout + "\n")
    if p.returncode != 0:
        raise RuntimeError(f"command failed ({p.returncode}): {' '.join(map(str, cmd))}\n{p.stdout}")
    return p.stdout, wall, cpu


class Bench:
    def __init__(self, args):
        self.args = args
        self.out = Path(args.out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "img").mkdir(exist_ok=True)
        self.log = self.out / "commands.log"
        self.binary = ROOT / "target" / "release" / "voltrace"
        self.py = sys.executable
        self.env = dict(os.environ)
        self.warm_home = self.out / "drjit-home"
        self.warm_home.mkdir(exist_ok=True)

    # ---------------------------------------------------------------- scenes
    def scene_file(self, scene):
        """The TOML to render; with --rr off a copy with rr_depth = NO_RR
        (written to scenes/peer/generated/, paths rewritten)."""
        src = ROOT / "scenes" / "peer" / f"peer-{scene}.toml"
        if self.args.rr == "default":
            return src
        text = src.read_text()
        text = re.sub(r"^rr_depth = \d+$", f"rr_depth = {NO_RR}", text, flags=re.M)
        text = re.sub(r'^file = "', 'file = "../', text, flags=re.M)
        text = text.replace('file = "../generated/', 'file = "')
        dst = ROOT / "scenes" / "peer" / "generated" / f"peer-{scene}-rr-off.toml"
        dst.write_text(text)
        return dst

    # -------------------------------------------------------------- renderers
    def voltrace(self, scene, spp, seed, out, max_depth=None):
        cmd = [self.binary, "render", self.scene_file(scene), "--spp", str(spp), "--seed", str(seed),
               "--threads", str(self.args.threads), "--out", out]
        if max_depth is not None:
            cmd += ["--max-depth", str(max_depth)]
        text, wall, cpu = run(cmd, log=self.log)
        m = re.search(r"in ([0-9.]+) s \(setup ([0-9.]+) s\)", text)
        rays = re.search(r"([0-9.]+) rays/path", text)
        return {"render_s": float(m.group(1)), "setup_s": float(m.group(2)),
                "rays_per_path": float(rays.group(1)), "proc_wall_s": wall, "proc_cpu_s": cpu}

    def mitsuba(self, variant, scene, spp, seed, out, max_depth=None, cold=False):
        env = dict(self.env)
        if cold:
            # An empty Dr.Jit kernel cache: the warm-up then includes LLVM compilation.
            home = self.out / f"drjit-cold-{scene}-{os.getpid()}-{seed}"
            home.mkdir(exist_ok=True)
            env["HOME"] = str(home)
        else:
            env["HOME"] = str(self.warm_home)
        js = Path(str(out) + ".json")
        cmd = [self.py, HERE / "mitsuba_render.py", self.scene_file(scene), "--variant", variant,
               "--spp", str(spp), "--seed", str(seed), "--threads", str(self.args.threads),
               "--out", out, "--json", js, "--baseline"]
        if max_depth is not None:
            cmd += ["--max-depth", str(max_depth)]
        if self.args.rr == "off":
            cmd += ["--rr-depth", str(NO_RR)]
        _, wall, cpu = run(cmd, env=env, log=self.log)
        res = json.loads(js.read_text())
        res.update(proc_wall_s=wall, proc_cpu_s=cpu)
        if cold:
            subprocess.run(["rm", "-rf", str(env["HOME"])])
        return res

    # -------------------------------------------------------------- reference
    def reference(self, scene, spp, max_depth=None, tag=""):
        name = f"ref-{scene}{tag}-rr{self.args.rr}-{spp}.exr"
        path = self.out / "refs" / name
        path.parent.mkdir(exist_ok=True)
        src = self.scene_file(scene)
        fresh = not path.exists() or path.stat().st_mtime < src.stat().st_mtime or self.args.fresh_ref
        if fresh:
            print(f"  reference {scene}{tag}: voltrace, {spp} spp ...", flush=True)
            r = self.voltrace(scene, spp, 999_999, path, max_depth)
            print(f"    {r['render_s']:.1f} s", flush=True)
        return compare.read_voltrace_exr(path)

    # ------------------------------------------------------------ depth check
    def depth_check(self, mode):
        rows = []
        for depth in mode["depth_checks"]:
            ref, ref_var = self.reference("fog", mode["depth_spp"] * 8, max_depth=depth, tag=f"-depth{depth}")
            runs = {"voltrace": [], "llvm_ad_rgb": []}
            for k in range(2):
                for r in runs:
                    img = self.out / "img" / f"depth{depth}-{r}-{k}"
                    if r == "voltrace":
                        self.voltrace("fog", mode["depth_spp"], 10 + k, str(img) + ".exr", depth)
                        runs[r].append(compare.read_voltrace_exr(str(img) + ".exr")[0])
                    else:
                        self.mitsuba(r, "fog", mode["depth_spp"], 10 + k, str(img) + ".npy", depth)
                        runs[r].append(np.load(str(img) + ".npy"))
            for r, imgs in runs.items():
                a = compare.agreement(imgs, ref, ref_var)
                rows.append({"max_depth": depth, "renderer": r, **a})
        return rows

    # ------------------------------------------------------------ main runs
    def main_runs(self, mode, scenes, renderers):
        records = []
        for rnd in range(mode["repeats"]):
            for scene in scenes:
                order = renderers[rnd % len(renderers):] + renderers[:rnd % len(renderers)]
                for r in order:
                    spp = mode["spp"][r]
                    seed = 1 + rnd
                    img = self.out / "img" / f"{scene}-{r}-{rnd}"
                    print(f"  round {rnd + 1}/{mode['repeats']} {scene:6s} {r:12s} {spp} spp", flush=True)
                    if r == "voltrace":
                        base = self.voltrace(scene, 1, 500 + rnd, self.out / "img" / "baseline.exr")
                        res = self.voltrace(scene, spp, seed, str(img) + ".exr")
                        # Marginal cost per spp: the 1-spp run carries the fixed costs
                        # (process start, load, BVH build, thread pool, EXR writing).
                        res["wall_per_spp"] = (res["render_s"] - base["render_s"]) / (spp - 1)
                        res["cpu_per_spp"] = (res["proc_cpu_s"] - base["proc_cpu_s"]) / (spp - 1)
                        res["image"] = str(img) + ".exr"
                    else:
                        res = self.mitsuba(r, scene, spp, seed, str(img) + ".npy", cold=(rnd == 0))
                        res["wall_per_spp"] = (res["wall_s"] - res["base_wall_s"]) / (spp - 1)
                        res["cpu_per_spp"] = (res["cpu_s"] - res["base_cpu_s"]) / (spp - 1)
                        res["image"] = str(img) + ".npy"
                    res.update(scene=scene, renderer=r, round=rnd, spp=spp, load=os.getloadavg()[0])
                    records.append(res)
        return records

    # ------------------------------------------------------------ floor
    def floor(self):
        if self.args.skip_floor:
            return {}
        print("  ray-cast floor: cargo bench --bench raycast_floor", flush=True)
        run(["cargo", "bench", "--bench", "raycast_floor", "--", "--warm-up-time", "1",
             "--measurement-time", str(self.args.floor_time)], log=self.log)
        return read_floor()


def read_floor():
    """ns per ray from criterion's estimates of benches/raycast_floor.rs."""
    base = ROOT / "target" / "criterion"
    meta = ROOT / "target" / "peer" / "raycast_floor.json"
    if not meta.exists():
        return {}
    info = json.loads(meta.read_text())
    out = {}
    for scene, m in info.items():
        row = {"triangles": m["triangles"]}
        for kind in ("obvhs", "voltrace", "brute_force"):
            est = base / f"raycast_floor_{scene}" / kind / "new" / "estimates.json"
            if est.exists():
                e = json.loads(est.read_text())
                row[f"{kind}_ns_per_ray"] = e["median"]["point_estimate"] / m["rays"]
        out[scene] = row
    return out


def summarise(records, refs, floor, pixels):
    rows = []
    by = {}
    for rec in records:
        by.setdefault((rec["scene"], rec["renderer"]), []).append(rec)
    for (scene, r), recs in by.items():
        ref, ref_var = refs[scene]
        imgs = [compare.read_voltrace_exr(x["image"])[0] if x["image"].endswith(".exr")
                else np.load(x["image"]) for x in recs]
        mses = [compare.mse(i, ref, ref_var) for i in imgs]
        spp = recs[0]["spp"]
        wall = statistics.median(x["wall_per_spp"] for x in recs)
        cpu = statistics.median(x["cpu_per_spp"] for x in recs)
        m = float(np.mean(mses))
        row = {
            "scene": scene, "renderer": r, "spp": spp, "runs": len(recs),
            "wall_ms_per_spp": 1e3 * wall, "cpu_ms_per_spp": 1e3 * cpu,
            "mse": m, "rmse": float(np.sqrt(max(m, 0.0))),
            "rel_rmse": float(np.sqrt(max(m, 0.0)) / ref.mean()),
            # MSE at 1 spp (x spp) times time of 1 spp: independent of spp.
            "eff_cpu": 1.0 / (m * spp * cpu) if m > 0 else float("inf"),
            "eff_wall": 1.0 / (m * spp * wall) if m > 0 else float("inf"),
            "agreement": compare.agreement(imgs, ref, ref_var),
            "load_median": statistics.median(x["load"] for x in recs),
        }
        if r == "voltrace":
            row["rays_per_path"] = statistics.median(x["rays_per_path"] for x in recs)
            row["cpu_ns_per_path"] = 1e9 * cpu / pixels
        else:
            jits = [x.get("jit_s") for x in recs if x.get("jit_s") is not None]
            if jits:
                row["jit_cold_s"] = jits[0]
                row["jit_warm_s"] = statistics.median(jits[1:]) if len(jits) > 1 else float("nan")
        rows.append(row)
    for row in rows:
        v = next((x for x in rows if x["scene"] == row["scene"] and x["renderer"] == "voltrace"), None)
        if v and row is not v:
            row["voltrace_eff_ratio_cpu"] = v["eff_cpu"] / row["eff_cpu"]
            row["voltrace_eff_ratio_wall"] = v["eff_wall"] / row["eff_wall"]
            row["voltrace_cpu_ratio"] = v["cpu_ms_per_spp"] / row["cpu_ms_per_spp"]
        if row["renderer"] == "voltrace" and row["scene"] in floor:
            f = floor[row["scene"]]
            if "obvhs_ns_per_ray" in f:
                row["floor_ns_per_path"] = row["rays_per_path"] * f["obvhs_ns_per_ray"]
                row["floor_ratio"] = row["cpu_ns_per_path"] / row["floor_ns_per_path"]
    return rows


def markdown(rows, depth_rows, floor, args, mode_name, started):
    L = []
    L.append(f"peer benchmark, mode {mode_name}, --rr {args.rr}, {args.threads} threads, "
             f"started {started}; load average during runs: "
             f"{min(r['load_median'] for r in rows):.1f}-{max(r['load_median'] for r in rows):.1f}")
    L.append("")
    L.append("| scene | renderer | spp x runs | wall ms/spp | CPU ms/spp | rel. RMSE | "
             "eff 1/(MSE x CPU s) | voltrace eff ratio (CPU / wall) | voltrace CPU/spp ratio |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ratio = (f"{r['voltrace_eff_ratio_cpu']:.2f} / {r['voltrace_eff_ratio_wall']:.2f}"
                 if "voltrace_eff_ratio_cpu" in r else "-")
        cr = f"{r['voltrace_cpu_ratio']:.2f}" if "voltrace_cpu_ratio" in r else "-"
        L.append(f"| {r['scene']} | {r['renderer']} | {r['spp']} x {r['runs']} | "
                 f"{r['wall_ms_per_spp']:.1f} | {r['cpu_ms_per_spp']:.1f} | {r['rel_rmse']:.4f} | "
                 f"{r['eff_cpu']:.4g} | {ratio} | {cr} |")
    L.append("")
    L.append("Agreement with the shared reference (voltrace, high spp): mean ratio +- standard error, "
             "noise-normalised squared deviation D over 8x8 blocks and pixels (about 1 when unbiased; "
             "+- its standard error).")
    L.append("")
    L.append("| scene | renderer | mean ratio | D (8x8 blocks) | D (pixels) |")
    L.append("|---|---|---|---|---|")
    for r in rows:
        a = r["agreement"]
        db = f"{a['D_block']:.2f} +- {a['D_block_se']:.2f}" if "D_block" in a else "-"
        dp = f"{a['D_pixel']:.3f} +- {a['D_pixel_se']:.3f}" if "D_pixel" in a else "-"
        L.append(f"| {r['scene']} | {r['renderer']} | {a['mean_ratio']:.4f} +- {a['mean_ratio_se']:.4f} "
                 f"| {db} | {dp} |")
    if depth_rows:
        L.append("")
        L.append("Depth mapping check (fog scene; voltrace max_depth = D, Mitsuba max_depth = D + 1), "
                 "against a voltrace reference at the same D:")
        L.append("")
        L.append("| voltrace max_depth | renderer | mean ratio | D (8x8 blocks) |")
        L.append("|---|---|---|---|")
        for d in depth_rows:
            L.append(f"| {d['max_depth']} | {d['renderer']} | {d['mean_ratio']:.4f} +- "
                     f"{d['mean_ratio_se']:.4f} | {d['D_block']:.2f} +- {d['D_block_se']:.2f} |")
    jit = [r for r in rows if "jit_cold_s" in r]
    if jit:
        L.append("")
        L.append("Mitsuba JIT overhead (first render in a process minus the same spp of the timed "
                 "render; cold = empty kernel cache, warm = kernels loaded from the disk cache):")
        L.append("")
        L.append("| scene | variant | cold s | warm s |")
        L.append("|---|---|---|---|")
        for r in jit:
            L.append(f"| {r['scene']} | {r['renderer']} | {r['jit_cold_s']:.2f} | {r['jit_warm_s']:.2f} |")
    fl = [r for r in rows if "floor_ns_per_path" in r]
    if fl:
        L.append("")
        L.append("Ray-cast floor (benches/raycast_floor.rs, one thread, CPU time): rays/path (voltrace "
                 "summary) x ns per incoherent closest-hit ray of a bare obvhs CWBVH traversal; voltrace "
                 "CPU ns per path (CPU time per spp / pixels) against it.")
        L.append("")
        L.append("| scene | triangles | rays/path | obvhs ns/ray | voltrace intersect ns/ray | brute force ns/ray "
                 "| floor ns/path | voltrace CPU ns/path | ratio |")
        L.append("|---|---|---|---|---|---|---|---|---|")
        for r in fl:
            f = floor[r["scene"]]
            L.append(f"| {r['scene']} | {f['triangles']} | {r['rays_per_path']:.2f} | "
                     f"{f['obvhs_ns_per_ray']:.1f} | {f.get('voltrace_ns_per_ray', float('nan')):.1f} | "
                     f"{f.get('brute_force_ns_per_ray', float('nan')):.1f} | "
                     f"{r['floor_ns_per_path']:.0f} | {r['cpu_ns_per_path']:.0f} | {r['floor_ratio']:.1f}x |")
    return "\n".join(L) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small settings (a few minutes)")
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--renderers", default=",".join(RENDERERS))
    ap.add_argument("--repeats", type=int)
    ap.add_argument("--spp", help="renderer=spp,... overriding the mode's")
    ap.add_argument("--ref-spp", type=int)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rr", choices=["default", "off"], default="default",
                    help="default: each renderer's own Russian roulette from the same rr_depth; "
                         "off: no Russian roulette in either")
    ap.add_argument("--fresh-ref", action="store_true", help="re-render cached references")
    ap.add_argument("--skip-floor", action="store_true")
    ap.add_argument("--skip-depth-check", action="store_true")
    ap.add_argument("--floor-time", type=float, default=3.0)
    ap.add_argument("--out-dir", default=str(ROOT / "target" / "peer" / "run"))
    args = ap.parse_args()
    mode_name = "quick" if args.quick else "full"
    mode = dict(MODES[mode_name])
    mode["spp"] = dict(mode["spp"])
    if args.repeats:
        mode["repeats"] = args.repeats
    if args.ref_spp:
        mode["ref_spp"] = args.ref_spp
    if args.spp:
        for kv in args.spp.split(","):
            k, v = kv.split("=")
            mode["spp"][k] = int(v)
    scenes = args.scenes.split(",")
    renderers = args.renderers.split(",")
    if "voltrace" not in renderers:
        renderers.insert(0, "voltrace")
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    b = Bench(args)
    print(f"peer benchmark ({mode_name}): scenes {scenes}, renderers {renderers}, {mode}", flush=True)
    refs = {s: b.reference(s, mode["ref_spp"]) for s in scenes}
    depth_rows = [] if args.skip_depth_check else b.depth_check(mode)
    records = b.main_runs(mode, scenes, renderers)
    floor = b.floor()
    pixels = refs[scenes[0]][0].shape[0] * refs[scenes[0]][0].shape[1]
    rows = summarise(records, refs, floor, pixels)
    md = markdown(rows, depth_rows, floor, args, mode_name, started)
    (b.out / "results.json").write_text(json.dumps(
        {"mode": mode, "args": vars(args), "rows": rows, "depth": depth_rows, "floor": floor,
         "records": records}, indent=1, default=str))
    (b.out / "results.md").write_text(md)
    print()
    print(md)
    print(f"(written to {b.out / 'results.md'} and results.json)")


if __name__ == "__main__":
    main()
