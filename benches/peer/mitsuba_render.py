#!/usr/bin/env python3
"""Renders a voltrace peer scene with Mitsuba 3 and times it.

The Mitsuba scene is built from the voltrace TOML file itself (parsed with
tomllib), key by key, so both renderers see the same numbers; the mapping is
documented in benches/peer/README.md and enforced here: a key this script does
not know how to map is an error, never silently dropped.

    mitsuba_render.py SCENE.toml --variant llvm_ad_rgb --spp 16 --seed 1 \
        --out img.npy --json timing.json [--max-depth D] [--rr-depth R] [--threads 2]

`--max-depth` and `--rr-depth` are given in voltrace's semantics (real
scattering events) and mapped to Mitsuba's (path vertices). The image is saved
as a float32 numpy array (height, width, 3); the JSON holds the timings:

- `load_s`: scene loading (mi.load_dict), wall seconds;
- `warmup_wall_s`, `warmup_cpu_s`: a first render of `--warmup-spp` samples per
  pixel (JIT variants only: tracing, LLVM compilation or a kernel-cache load);
- `wall_s`, `cpu_s`: the timed render(s) of `--spp` samples, after the warm-up,
  split into passes of at most `--max-lanes` paths (each pass reuses the
  warm-up's kernel when its size matches);
- `base_wall_s`, `base_cpu_s` (with `--baseline`): a timed 1-spp render, so
  that the caller can report marginal costs per spp;
- `jit_s`: warm-up wall time minus the timed render's wall time scaled to the
  warm-up's spp, i.e. the one-off cost of tracing and compiling.

CPU time is getrusage(RUSAGE_SELF) user + system, which includes every
Dr.Jit / Mitsuba worker thread of this process.
"""
import argparse
import json
import os
import resource
import sys
import time
import tomllib

import numpy as np


def cpu_seconds():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


class MappingError(Exception):
    pass


def expect_keys(table, allowed, where):
    extra = set(table) - set(allowed)
    if extra:
        raise MappingError(f"{where}: no Mitsuba mapping for key(s) {sorted(extra)}")


def rgb(value):
    if isinstance(value, (int, float)):
        return [float(value)] * 3
    if isinstance(value, list) and len(value) == 3:
        return [float(v) for v in value]
    raise MappingError(f"not a colour: {value!r}")


def phase(desc, where):
    if desc is None:
        return {"type": "isotropic"}
    expect_keys(desc, ["type", "g"], where)
    if desc["type"] == "isotropic":
        return {"type": "isotropic"}
    if desc["type"] == "hg":
        # Both renderers: g > 0 scatters forward (voltrace mu = dot(d_in, d_out);
        # Mitsuba's hg plugin documents the same sign convention).
        return {"type": "hg", "g": float(desc["g"])}
    raise MappingError(f"{where}: phase type {desc['type']!r} has no mapping")


def sigma_t_albedo(m, where):
    """(sigma_t, albedo) of a grey medium given either way in voltrace."""
    if "sigma_t" in m:
        return float(m["sigma_t"]), float(m["albedo"])
    sa, ss = m.get("sigma_a", 0.0), m.get("sigma_s", 0.0)
    if not all(isinstance(v, (int, float)) for v in (sa, ss)):
        raise MappingError(f"{where}: only grey media are mapped")
    st = float(sa) + float(ss)
    return st, (float(ss) / st if st > 0 else 0.0)


def read_vol(path):
    """A Mitsuba 3 .vol file (version 3, float32): (data zyx1, bbox min, bbox max)."""
    import struct

    with open(path, "rb") as f:
        head = f.read(48)
        if head[:3] != b"VOL" or head[3] != 3:
            raise MappingError(f"{path}: not a version-3 .vol file")
        enc, nx, ny, nz, ch = struct.unpack("<5i", head[4:24])
        bbox = struct.unpack("<6f", head[24:48])
        data = np.fromfile(f, dtype="<f4", count=nx * ny * nz * ch)
    if enc != 1 or ch != 1 or data.size != nx * ny * nz:
        raise MappingError(f"{path}: expected one float32 channel")
    return data.reshape(nz, ny, nx, 1), bbox[:3], bbox[3:]


def medium(mi, name, m, scene_dir):
    where = f"media.{name}"
    common = ["type", "sigma_t", "albedo", "sigma_a", "sigma_s", "phase"]
    if m["type"] == "homogeneous":
        expect_keys(m, common, where)
        st, alb = sigma_t_albedo(m, where)
        return {
            "type": "homogeneous",
            "sigma_t": st,
            "albedo": alb,
            "phase": phase(m.get("phase"), where + ".phase"),
        }
    if m["type"] == "heterogeneous":
        # `majorant` is voltrace's majorant grid; Mitsuba 3.9's heterogeneous
        # medium always uses one global majorant (scale * max of the grid).
        expect_keys(m, common + ["density", "density_scale", "majorant"], where)
        dens = m["density"]
        expect_keys(dens, ["type", "file"], where + ".density")
        if dens["type"] != "vol":
            raise MappingError(f"{where}.density: only .vol grids are mapped")
        data, lo, hi = read_vol(os.path.join(scene_dir, dens["file"]))
        st, alb = sigma_t_albedo(m, where)
        scale = float(m.get("density_scale", 1.0)) * st
        lo, hi = np.array(lo), np.array(hi)
        # gridvolume's local space is the unit cube; samples sit at voxel
        # centres, trilinear, clamped at the faces (as in voltrace).
        to_world = mi.ScalarTransform4f().translate(lo.tolist()).scale((hi - lo).tolist())
        return {
            "type": "heterogeneous",
            "sigma_t": {
                "type": "gridvolume",
                "grid": mi.VolumeGrid(np.ascontiguousarray(data, dtype=np.float32)),
                "to_world": to_world,
                "filter_type": "trilinear",
                "wrap_mode": "clamp",
            },
            "scale": scale,
            "albedo": alb,
            "phase": phase(m.get("phase"), where + ".phase"),
        }
    raise MappingError(f"{where}: medium type {m['type']!r} has no mapping")


def build_scene_dict(mi, path, spp, max_depth, rr_depth):
    with open(path, "rb") as f:
        desc = tomllib.load(f)
    scene_dir = os.path.dirname(os.path.abspath(path))
    expect_keys(desc, ["render", "camera", "materials", "media", "meshes"], path)
    r = desc.get("render", {})
    # `transmittance` picks voltrace's shadow-ray estimator (an algorithm, not
    # the scene): Mitsuba's volpath has ratio tracking only (README,
    # "Differences that cannot be removed").
    expect_keys(r, ["width", "height", "spp", "max_depth", "rr_depth", "integrator", "transmittance"],
                path + ": render")
    if r.get("integrator", "volpath") != "volpath":
        raise MappingError(f"{path}: render.integrator: only volpath is mapped")
    if max_depth is None:
        max_depth = r.get("max_depth", 64)
    if rr_depth is None:
        rr_depth = r.get("rr_depth", 5)
    # voltrace counts real scattering events (D events: D + 1 segments);
    # Mitsuba counts path vertices after the camera (1 = emitters seen directly).
    mi_max_depth = -1 if max_depth == "unlimited" else int(max_depth) + 1
    # voltrace rolls after real event number rr_depth (depth >= rr_depth after the
    # increment); Mitsuba rolls at the top of its loop when depth > rr_depth.
    mi_rr_depth = max(int(rr_depth) - 1, 0)
    cam = desc["camera"]
    expect_keys(cam, ["from", "at", "up", "fov"], path + ": camera")
    T = mi.ScalarTransform4f
    out = {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": mi_max_depth, "rr_depth": mi_rr_depth},
        "sensor": {
            "type": "perspective",
            "fov": float(cam.get("fov", 40.0)),
            "fov_axis": "y",  # voltrace's fov is vertical
            "to_world": T().look_at(
                origin=cam["from"], target=cam["at"], up=cam.get("up", [0.0, 1.0, 0.0])
            ),
            "sampler": {"type": "independent", "sample_count": spp},
            "film": {
                "type": "hdrfilm",
                "width": int(r.get("width", 320)),
                "height": int(r.get("height", 240)),
                "pixel_format": "rgb",
                "rfilter": {"type": "box"},  # voltrace: uniform jitter in the pixel
                "sample_border": False,
            },
        },
    }
    media = {n: medium(mi, n, m, scene_dir) for n, m in desc.get("media", {}).items()}
    materials = desc.get("materials", {})
    for i, mesh in enumerate(desc.get("meshes", [])):
        where = f"{path}: meshes[{i}]"
        expect_keys(mesh, ["file", "material", "interior", "exterior"], where)
        shape = {
            "type": "obj",
            "filename": os.path.join(scene_dir, mesh["file"]),
            # voltrace shades with the geometric normal when the OBJ has none.
            "face_normals": True,
        }
        mat = mesh["material"]
        if mat == "null":
            shape["bsdf"] = {"type": "null"}
        else:
            md = materials[mat]
            if md["type"] == "diffuse":
                expect_keys(md, ["type", "albedo"], f"{where}: materials.{mat}")
                shape["bsdf"] = {
                    "type": "diffuse",
                    "reflectance": {"type": "rgb", "value": rgb(md["albedo"])},
                }
            elif md["type"] == "emissive":
                expect_keys(md, ["type", "radiance", "albedo"], f"{where}: materials.{mat}")
                # voltrace's emitters are one-sided (along the winding normal) and
                # absorb (albedo 0 by default); Mitsuba's area emitter is one-sided
                # and the shape's BSDF would default to a grey diffuse: make it black.
                shape["emitter"] = {
                    "type": "area",
                    "radiance": {"type": "rgb", "value": rgb(md["radiance"])},
                }
                shape["bsdf"] = {
                    "type": "diffuse",
                    "reflectance": {"type": "rgb", "value": rgb(md.get("albedo", 0.0))},
                }
            else:
                raise MappingError(f"{where}: material type {md['type']!r} has no mapping")
        if "interior" in mesh:
            shape["interior"] = media[mesh["interior"]]
        if "exterior" in mesh:
            shape["exterior"] = media[mesh["exterior"]]
        out[f"mesh{i}"] = shape
    return out


def render_passes(mi, dr, scene, spp, seed, max_lanes):
    """Renders `spp` samples per pixel in passes of at most `max_lanes` paths;
    returns (image, wall seconds, cpu seconds)."""
    film = scene.sensors()[0].film()
    pixels = film.size()[0] * film.size()[1]
    per_pass = max(1, min(spp, max_lanes // pixels))
    acc = None
    done = 0
    k = 0
    c0, t0 = cpu_seconds(), time.perf_counter()
    while done < spp:
        n = min(per_pass, spp - done)
        img = mi.render(scene, spp=n, seed=seed * 1000 + k)
        a = np.array(img, dtype=np.float64)  # forces evaluation
        acc = a * n if acc is None else acc + a * n
        done += n
        k += 1
    dr.sync_thread()
    wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    return (acc / spp).astype(np.float32), wall, cpu


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--spp", type=int, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-depth", default=None, help='voltrace semantics: events, or "unlimited"')
    ap.add_argument("--rr-depth", type=int, default=None, help="voltrace semantics")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--warmup-spp", type=int, default=None, help="default: the timed pass size")
    ap.add_argument("--no-warmup", action="store_true")
    ap.add_argument("--max-lanes", type=int, default=1 << 21)
    ap.add_argument("--baseline", action="store_true",
                    help="also time a 1-spp render (base_wall_s, base_cpu_s) for marginal costs")
    ap.add_argument("--out", required=True)
    ap.add_argument("--json", required=True)
    args = ap.parse_args()

    import drjit as dr
    import mitsuba as mi

    mi.set_variant(args.variant)
    if args.threads:
        dr.set_thread_count(args.threads)
    max_depth = args.max_depth
    if max_depth is not None and max_depth != "unlimited":
        max_depth = int(max_depth)
    try:
        d = build_scene_dict(mi, args.scene, args.spp, max_depth, args.rr_depth)
    except MappingError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    scene = mi.load_dict(d)
    load_s = time.perf_counter() - t0
    pixels = d["sensor"]["film"]["width"] * d["sensor"]["film"]["height"]
    pass_spp = max(1, min(args.spp, args.max_lanes // pixels))
    res = {"variant": args.variant, "spp": args.spp, "load_s": load_s, "pass_spp": pass_spp}
    jit = args.variant.startswith(("llvm", "cuda"))
    if jit and not args.no_warmup:
        wspp = args.warmup_spp or pass_spp
        _, ww, wc = render_passes(mi, dr, scene, wspp, args.seed + 7919, args.max_lanes)
        res.update(warmup_spp=wspp, warmup_wall_s=ww, warmup_cpu_s=wc)
        # Every other pass size the timed renders use, so that none of them
        # traces or compiles (Python integers can be baked into kernels).
        sizes = {args.spp % pass_spp} | ({1} if args.baseline else set())
        for n in sorted(sizes - {0, wspp}):
            render_passes(mi, dr, scene, n, args.seed + 7907, args.max_lanes)
    if args.baseline:
        _, bw, bc = render_passes(mi, dr, scene, 1, args.seed + 7883, args.max_lanes)
        res.update(base_wall_s=bw, base_cpu_s=bc)
    img, wall, cpu = render_passes(mi, dr, scene, args.spp, args.seed, args.max_lanes)
    res.update(wall_s=wall, cpu_s=cpu)
    if "warmup_wall_s" in res:
        res["jit_s"] = res["warmup_wall_s"] - wall * res["warmup_spp"] / args.spp
    np.save(args.out, img)
    with open(args.json, "w") as f:
        json.dump(res, f, indent=1)
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
