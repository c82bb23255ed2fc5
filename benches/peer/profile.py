#!/usr/bin/env python3
"""Where voltrace's time goes per scattering event, on each peer scene.

Two instruments, both from the distribution (valgrind, linux-perf):

- callgrind (`valgrind --tool=callgrind`): exact instruction counts per function
  (self cost), independent of machine load, and the number of calls of each
  function, from which the number of scattering events is read (calls of the
  phase-function and BSDF samplers). Inlined code is charged to the function it
  was inlined into (e.g. `Geometry::intersect` into `volpath::radiance`).
- perf (`perf record -e cpu-clock`): sampled time per symbol; this VM has no
  hardware counters (`perf stat -e instructions true` says "not supported"),
  but the software clock works. Time includes cache misses, which instruction
  counts do not.

    python3 benches/peer/profile.py [--scenes fog,thick] [--no-perf] [--spp-scale 1]

Prints one markdown table per instrument: the share of each category, and
instructions (or ns) per scattering event. Raw data stay in target/peer/prof/.
"""
import argparse
import re
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
OUT = ROOT / "target" / "peer" / "prof"
BIN = ROOT / "target" / "release" / "voltrace"

# (category, regex on the demangled function name); first match wins.
CATEGORIES = [
    ("setup and output (not per event)", r"miniz|exr::|png::|tobj|voltrace::(output|scene|geometry::obj|geometry::mesh)"
                                         r"|build_cwbvh|obvhs::(ploc|cwbvh::builder|cwbvh::bvh2_to_cwbvh|bvh2)|Bvh2Converter"
                                         r"|PlocBuilder|reinsertion|Accel::new|Geometry::new|majorant::.*build|rayon|alloc"
                                         r"|memcpy|memmove"),
    ("BVH traversal", r"accel::Accel::(intersect|occluded)|obvhs::(cwbvh::traverse|ray)"),
    ("triangle tests", r"accel::Shear::"),
    ("hit record", r"Geometry::surface_hit|Scene::medium_after|offset_ray_origin"),
    ("density lookups (grid)", r"medium::grid::|::density$"),
    ("free flight / tracking", r"estimator::(sample_free_flight|closed_form::free_flight|delta|spectral|tracking)"
                               r"|medium::(grid|dda|majorant|heterogeneous|density|homogeneous)"),
    ("shadow transmittance", r"estimator::(transmittance|ratio|residual|march|unbiased_march|closed_form)"
                             r"|transport::(shadow_transmittance|walk_transmittance)"),
    ("phase functions", r"voltrace::phase::"),
    ("light sampling / NEE / MIS", r"voltrace::light::|transport::(direct_light|emission_weight)|power_heuristic"),
    ("BSDF", r"voltrace::material::"),
    ("RNG", r"voltrace::sampling::|rand_pcg|rand_core|Pcg"),
    ("path loop (volpath::radiance)", r"integrator::volpath::"),
    ("camera, pixel loop, film", r"voltrace::(camera|render|film)::"),
    ("libm (exp, log, sincos)", r"^__(expf|logf|sincosf|powf|exp|log|sqrtf|cosf|sinf)"),
]
# Every scattering vertex (medium or surface) makes one next-event estimate,
# which samples one light: calls of Light::sample count scattering events.
EVENT_FNS = r"voltrace::light::Light::sample$"


def category(name):
    for cat, rx in CATEGORIES:
        if re.search(rx, name):
            return cat
    return "other"


def parse_callgrind(path):
    """(self cost by function, calls by callee function, total)."""
    names = {}
    self_cost = defaultdict(int)
    calls = defaultdict(int)
    callcost = defaultdict(int)
    fn = None
    pending_call = None

    def resolve(spec):
        m = re.match(r"\((\d+)\)(?: (.*))?", spec)
        if not m:
            return spec
        if m.group(2):
            names[m.group(1)] = m.group(2)
        return names.get(m.group(1), spec)

    cfn = None
    after_calls = False
    for line in open(path, errors="replace"):
        line = line.rstrip("\n")
        if line.startswith("fn="):
            fn = resolve(line[3:])
            after_calls = False
        elif line.startswith("cfn="):
            cfn = resolve(line[4:])
        elif line.startswith("calls="):
            calls[cfn] += int(line[6:].split()[0])
            after_calls = True
        elif line and (line[0].isdigit() or line[0] in "+-*"):
            parts = line.split()
            if len(parts) >= 2:
                if after_calls:
                    after_calls = False  # inclusive cost of the call: not self cost
                    callcost[(fn, cfn)] += int(parts[1])
                elif fn is not None:
                    self_cost[fn] += int(parts[1])
        elif line.startswith(("cfi=", "cfl=")):
            pass
    return self_cost, calls, callcost, sum(self_cost.values())


def demangle(names):
    try:
        p = subprocess.run(["c++filt"], input="\n".join(names), capture_output=True, text=True)
        out = p.stdout.splitlines()
        if len(out) == len(names):
            return out
    except OSError:
        pass
    return names


def short(name):
    # `<T as Trait>::f` -> `T::f`, then drop generic arguments.
    name = re.sub(r"^<([^<>]*?) as [^<>]*>", r"\1", name)
    name = re.sub(r"<[^<>]*>", "", re.sub(r"<[^<>]*>", "", name))
    return re.sub(r"::h[0-9a-f]{16}$", "", name)


def run_callgrind(scene, res, spp):
    out = OUT / f"{scene}.callgrind"
    # Collect only inside voltrace::render::pass::run (the pass loop; with one thread the tiles
    # run nested in it on the same rayon worker): no loading, BVH build or
    # image writing in the counts.
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
           "--toggle-collect=voltrace::render::pass::run",
           str(BIN), "render", str(ROOT / "scenes" / "peer" / f"peer-{scene}.toml"),
           "--spp", str(spp), "--resolution", f"{res},{res}", "--threads", "1",
           "--out", str(OUT / f"{scene}-cg.exr")]
    if shutil.which("valgrind") is None:
        sys.exit("valgrind not found (Debian: apt-get install valgrind)")
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"callgrind failed: {p.stderr[-2000:]}")
    self_cost, calls, callcost, total = parse_callgrind(out)
    names = list(self_cost)
    dem = dict(zip(names, (short(n) for n in demangle(names))))
    cats = defaultdict(int)
    top = sorted(((c, dem[n]) for n, c in self_cost.items()), reverse=True)[:12]
    for n, c in self_cost.items():
        cats[category(dem[n])] += c
    call_names = list(calls)
    cdem = dict(zip(call_names, (short(n) for n in demangle(call_names))))
    events = sum(k for n, k in calls.items() if re.search(EVENT_FNS, cdem[n]))

    # Ray casting (BVH + triangles) on behalf of shadow rays: the inclusive cost
    # of Accel::intersect / occluded called from the transport module.
    every = set(names) | set(call_names) | {a for a, _ in callcost}
    alld = dict(zip(list(every), (short(n) for n in demangle(list(every)))))
    shadow_cast = sum(c for (a, b), c in callcost.items()
                      if re.search(r"transport::", alld.get(a, a)) and re.search(r"accel::Accel::", alld.get(b, b)))
    # Everything below voltrace::render::pass::run is the render; the rest is
    # loading, BVH build and writing the image.
    render_total = total
    rays = re.search(r"([0-9.]+) rays/path", p.stderr + p.stdout)
    return {"cats": cats, "total": total, "events": events, "top": top, "shadow_cast": shadow_cast,
            "render_total": render_total or total,
            "paths": res * res * spp, "rays_per_path": float(rays.group(1)) if rays else float("nan"),
            "cmd": " ".join(cmd[:2]) + " " + cmd[3] + " voltrace " + " ".join(cmd[5:-2])}


def run_perf(scene, res, spp):
    if shutil.which("perf") is None:
        print("perf not found (Debian: apt-get install linux-perf); skipping the time profile",
              file=sys.stderr)
        return None
    data = OUT / f"{scene}.perf"
    cmd = ["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000", "-o", str(data), "--",
           str(BIN), "render", str(ROOT / "scenes" / "peer" / f"peer-{scene}.toml"),
           "--spp", str(spp), "--resolution", f"{res},{res}", "--threads", "1",
           "--out", str(OUT / f"{scene}-perf.exr")]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return None
    rep = subprocess.run(["perf", "report", "-i", str(data), "--no-children", "--sort", "sym", "-n",
                          "--stdio", "-q"], capture_output=True, text=True).stdout
    samples = defaultdict(int)
    for line in rep.splitlines():
        m = re.match(r"\s*([0-9.]+)%\s+(\d+)\s+\[[.k]\]\s+(.*)", line)
        if m:
            samples[category(short(m.group(3).strip()))] += int(m.group(2))
    total = sum(samples.values())
    # -F 4000: one sample per 250 us of CPU time.
    return {"cats": {c: 100.0 * n / total for c, n in samples.items()},
            "seconds": {c: n / 4000.0 for c, n in samples.items()}, "paths": res * res * spp}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="fog,smoke,thick,mesh")
    ap.add_argument("--res", type=int, default=64, help="callgrind image edge (pixels)")
    ap.add_argument("--perf-res", type=int, default=128)
    ap.add_argument("--spp-scale", type=float, default=1.0)
    ap.add_argument("--no-perf", action="store_true")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    spp = {"fog": 16, "smoke": 16, "thick": 4, "mesh": 64}
    cg, pf = {}, {}
    for s in args.scenes.split(","):
        n = max(1, int(spp.get(s, 8) * args.spp_scale))
        print(f"profiling {s}: callgrind {args.res}^2 x {n} spp", file=sys.stderr, flush=True)
        cg[s] = run_callgrind(s, args.res, n)
        if not args.no_perf:
            print(f"profiling {s}: perf {args.perf_res}^2 x {n} spp", file=sys.stderr, flush=True)
            pf[s] = run_perf(s, args.perf_res, n)
    scenes = list(cg)
    cats = [c for c, _ in CATEGORIES if c not in ("RNG", "BSDF")] + ["other"]
    print("Instructions (callgrind, one thread, collected inside voltrace::render::pass::run only): "
          "share of the render, and instructions per scattering event (events = calls of "
          "Light::sample: one next-event estimate per event). RNG and BSDF code is inlined into "
          "its callers and counted there.\n")
    print("| category | " + " | ".join(scenes) + " |")
    print("|---|" + "---|" * len(scenes))
    setup = "setup and output (not per event)"
    for c in cats:
        if c == setup:
            continue
        cells = []
        for s in scenes:
            r = cg[s]
            v = r["cats"].get(c, 0)
            if c == "other":
                v = r["render_total"] - sum(x for k, x in r["cats"].items() if k not in (setup, "other"))
            per = v / r["events"] if r["events"] else float("nan")
            cells.append(f"{100 * v / r['render_total']:.1f}% ({per:.0f})")
        print(f"| {c} | " + " | ".join(cells) + " |")
    print("| (BVH + triangles on behalf of shadow rays) | " + " | ".join(
        f"{100 * cg[s]['shadow_cast'] / cg[s]['render_total']:.1f}% "
        f"({cg[s]['shadow_cast'] / max(cg[s]['events'], 1):.0f})" for s in scenes) + " |")
    print("| **render instructions per event** | " + " | ".join(
        f"{cg[s]['render_total'] / max(cg[s]['events'], 1):.0f}" for s in scenes) + " |")
    print("| events per path | " + " | ".join(f"{cg[s]['events'] / cg[s]['paths']:.2f}" for s in scenes) + " |")
    print("| rays per path | " + " | ".join(f"{cg[s]['rays_per_path']:.2f}" for s in scenes) + " |")
    print()
    for s in scenes:
        print(f"- {s}: `{cg[s]['cmd']}`; top self costs: " + ", ".join(
            f"{n} {100 * c / cg[s]['total']:.1f}%" for c, n in cg[s]["top"][:6]))
    if pf and all(pf.values()):
        print("\nTime (perf record -e cpu-clock, one thread): share of samples per category, and ns per "
              "scattering event (CPU time of the category / events; events per path from callgrind)\n")
        print("| category | " + " | ".join(scenes) + " |")
        print("|---|" + "---|" * len(scenes))
        for c in cats:
            cells = []
            for s in scenes:
                share = pf[s]["cats"].get(c, 0.0)
                ev = cg[s]["events"] / cg[s]["paths"] * pf[s]["paths"]
                cells.append(f"{share:.1f}% ({1e9 * pf[s]['seconds'].get(c, 0.0) / max(ev, 1):.0f})")
            print(f"| {c} | " + " | ".join(cells) + " |")
        print("| **total ns per event** | " + " | ".join(
            f"{1e9 * sum(pf[s]['seconds'].values()) / max(cg[s]['events'] / cg[s]['paths'] * pf[s]['paths'], 1):.0f}"
            for s in scenes) + " |")


if __name__ == "__main__":
    main()
