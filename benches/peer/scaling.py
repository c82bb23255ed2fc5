#!/usr/bin/env python3
"""Memory, mesh loading and scaling measurements of voltrace (issue 11 goals).

    python3 benches/peer/scaling.py [--quick]

Prints markdown tables for:

- peak memory per pixel: `/usr/bin/time -v` maximum resident set size of a
  2048x2048 render at 1 spp minus that of a 16x16 render of the same scene
  (the scene itself, the binary and the thread stacks cancel), divided by the
  pixel difference;
- loading and building a 1M-triangle OBJ (written by scenes/peer/make_assets.py
  --million into target/peer/): voltrace's `setup` time (parse, transform,
  closed-mesh check for medium boundaries, BVH build) as an opaque mesh and as a
  medium boundary, median of three;
- cost linear in spp and in pixels: CPU seconds (getrusage of the child) of
  renders at several spp and resolutions, minus a 1-spp 16x16 run, per
  path-sample;
- 1 against 2 threads: wall and CPU time of the same render.

All runs are alternated and repeated (medians); CPU time is reported next to
wall time because the machine may be shared.
"""
import argparse
import re
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
BIN = ROOT / "target" / "release" / "voltrace"
OUT = ROOT / "target" / "peer" / "scaling"


def child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def render(scene, spp, res, threads=2, extra=(), timev=False):
    out = OUT / "img.exr"
    cmd = [str(BIN), "render", str(scene), "--spp", str(spp), "--resolution", f"{res},{res}",
           "--threads", str(threads), "--out", str(out), *extra]
    if timev:
        cmd = ["/usr/bin/time", "-v"] + cmd
    c0, t0 = child_cpu(), time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, child_cpu() - c0
    if p.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr[-3000:]}")
    text = p.stdout + p.stderr
    m = re.search(r"in ([0-9.]+) s \(setup ([0-9.]+) s\)", text)
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
    return {"render_s": float(m.group(1)), "setup_s": float(m.group(2)), "wall_s": wall, "cpu_s": cpu,
            "rss_kib": int(rss.group(1)) if rss else None}


def memory(scenes, repeats):
    print("\n### Peak memory per pixel (2048x2048 at 1 spp minus 16x16)\n")
    print("| scene | peak RSS 16x16 (MiB) | peak RSS 2048x2048 (MiB) | bytes per pixel |")
    print("|---|---|---|---|")
    for s in scenes:
        small, big = [], []
        for _ in range(repeats):
            small.append(render(s, 1, 16, timev=True)["rss_kib"])
            big.append(render(s, 1, 2048, timev=True)["rss_kib"])
        a, b = statistics.median(small), statistics.median(big)
        per = (b - a) * 1024 / (2048 * 2048 - 16 * 16)
        print(f"| {s.stem} | {a / 1024:.1f} | {b / 1024:.1f} | {per:.0f} |")


def million(repeats):
    obj = ROOT / "target" / "peer" / "million.obj"
    if not obj.exists():
        subprocess.run([sys.executable, str(ROOT / "scenes" / "peer" / "make_assets.py"),
                        "--million", str(obj)], check=True, capture_output=True)
    head = ('[render]\nwidth = 16\nheight = 16\nspp = 1\n[camera]\nfrom = [0.0, 0.0, 4.0]\n'
            'at = [0.0, 0.0, 0.0]\n[materials.grey]\ntype = "diffuse"\nalbedo = 0.5\n'
            '[materials.lamp]\ntype = "emissive"\nradiance = 1.0\n[[meshes]]\n'
            'shape = { type = "quad", corner = [-1.0, 3.0, -1.0], u = [0.0, 0.0, 2.0], v = [2.0, 0.0, 0.0] }\n'
            'material = "lamp"\n')
    opaque = OUT / "million-opaque.toml"
    opaque.write_text(head + f'[[meshes]]\nfile = "{obj}"\nmaterial = "grey"\n')
    boundary = OUT / "million-boundary.toml"
    boundary.write_text(head + '[media.fog]\ntype = "homogeneous"\nsigma_t = 1.0\nalbedo = 0.5\n'
                        f'[[meshes]]\nfile = "{obj}"\nmaterial = "null"\ninterior = "fog"\n')
    print(f"\n### Loading and building a 1M-triangle OBJ ({obj.stat().st_size / 2**20:.0f} MiB, "
          "voltrace setup time: parse, checks, BVH)\n")
    print("| mesh as | setup s (median) | all runs | process wall s (median) |")
    print("|---|---|---|---|")
    res = {"opaque": [], "boundary": []}
    for _ in range(repeats):
        for k, f in (("opaque", opaque), ("boundary", boundary)):
            res[k].append(render(f, 1, 16))
    for k, rs in res.items():
        st = [r["setup_s"] for r in rs]
        print(f"| {k} | {statistics.median(st):.2f} | {', '.join(f'{x:.2f}' for x in st)} | "
              f"{statistics.median(r['wall_s'] for r in rs):.2f} |")


def linearity(scene, repeats, spps, resolutions, base_spp):
    print(f"\n### Cost linear in spp and pixels ({scene.stem}; CPU s minus a 16x16 1-spp run, "
          "per million path samples; median of repeats)\n")
    print("| resolution | spp | paths (M) | CPU s | wall s | CPU us per path | render wall us per path x threads |")
    print("|---|---|---|---|---|---|---|")
    cases = [(256, s) for s in spps] + [(r, base_spp) for r in resolutions if r != 256]
    runs = {c: [] for c in cases}
    base = []
    for _ in range(repeats):
        base.append(render(scene, 1, 16))
        for c in cases:
            runs[c].append(render(scene, c[1], c[0]))
    b = statistics.median(x["cpu_s"] for x in base)
    for (res, spp), rs in runs.items():
        paths = res * res * spp
        cpu = statistics.median(x["cpu_s"] for x in rs) - b
        wall = statistics.median(x["render_s"] for x in rs)
        print(f"| {res}x{res} | {spp} | {paths / 1e6:.2f} | {cpu:.2f} | {wall:.2f} | "
              f"{1e6 * cpu / paths:.3f} | {2e6 * wall / paths:.3f} |")


def threads(scenes, repeats, spp):
    print(f"\n### 1 against 2 threads (256x256, {spp} spp; medians, alternating)\n")
    print("| scene | wall 1 thread s | wall 2 threads s | speed-up | CPU 1 thread s | CPU 2 threads s |")
    print("|---|---|---|---|---|---|")
    for s in scenes:
        one, two = [], []
        for _ in range(repeats):
            one.append(render(s, spp, 256, threads=1))
            two.append(render(s, spp, 256, threads=2))
        w1 = statistics.median(x["render_s"] for x in one)
        w2 = statistics.median(x["render_s"] for x in two)
        c1 = statistics.median(x["cpu_s"] for x in one)
        c2 = statistics.median(x["cpu_s"] for x in two)
        print(f"| {s.stem} | {w1:.2f} | {w2:.2f} | {w1 / w2:.2f}x | {c1:.2f} | {c2:.2f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    peer = ROOT / "scenes" / "peer"
    fog, thick = peer / "peer-fog.toml", peer / "peer-thick.toml"
    reps = 1 if args.quick else 3
    with open("/proc/loadavg") as f:
        print(f"load average at start: {f.read().split()[0]}")
    memory([fog, peer / "peer-mesh.toml"], reps)
    million(3)
    if args.quick:
        linearity(fog, 1, [4, 8, 16], [128, 256], 8)
    else:
        linearity(fog, 3, [4, 8, 16, 32, 64], [128, 256, 512], 16)
    threads([fog, thick], reps + 1, 8 if args.quick else 32)
    with open("/proc/loadavg") as f:
        print(f"\nload average at end: {f.read().split()[0]}")


if __name__ == "__main__":
    main()
