"""Image statistics of the peer benchmark: reading voltrace EXRs, error against
a shared reference corrected for the reference's own noise, and the agreement
check between renderers.

Definitions (benches/peer/README.md):

- ``mse(img, ref)``: mean over pixels and channels of (img - ref)^2 minus the
  mean over pixels and channels of the reference's variance of the mean (its
  ``variance.*`` layer), i.e. an unbiased estimate of the squared error of
  ``img`` against the true image when ``img`` and ``ref`` are independent.
- ``agreement(runs, ref)``: from R >= 2 independent renders of one renderer,
  the mean ratio (renderer / reference, all pixels and channels) with its
  standard error, and the noise-normalised squared deviation

      D = mean_b (xbar_b - ref_b)^2 / mean_b (s_b^2 / R + var_ref_b)

  over 8x8-pixel blocks b (and over single pixels), where xbar_b is the mean
  of the R block means and s_b^2 their sample variance. D is about 1 when the
  renderer and the reference estimate the same image, and grows with any bias
  (a mirrored camera, a wrong depth mapping, a different phase convention).
  Its standard error is about sqrt(2 / B + 2 / (B (R - 1))) for B blocks
  (pixel positions for the pixel statistic).
"""
import numpy as np

BLOCK = 8


def read_voltrace_exr(path):
    """(mean (h, w, 3), variance of the mean (h, w, 3)) of a voltrace EXR."""
    import mitsuba as mi

    if not mi.variant():
        mi.set_variant("scalar_rgb")
    b = mi.Bitmap(str(path))
    names = [f.name for f in b.struct_()]
    a = np.array(b, dtype=np.float64)
    mean = a[..., [names.index(c) for c in ("R", "G", "B")]]
    var = a[..., [names.index(f"variance.{c}") for c in ("R", "G", "B")]]
    return mean, var


def mse(img, ref, ref_var):
    """Squared error of img against the truth, estimated with a noisy reference."""
    d = np.asarray(img, dtype=np.float64) - ref
    return float(np.mean(d * d) - np.mean(ref_var))


def _blocks(a, k=BLOCK):
    h, w = a.shape[0] // k * k, a.shape[1] // k * k
    a = a[:h, :w]
    return a.reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3))


def agreement(runs, ref, ref_var):
    """Agreement of R independent renders with the reference (see module doc)."""
    runs = np.stack([np.asarray(r, dtype=np.float64) for r in runs])
    n_runs = runs.shape[0]
    out = {"runs": n_runs}
    means = runs.mean(axis=(1, 2, 3))
    ref_mean = float(ref.mean())
    # Standard errors of the image means from per-pixel variances (pixels are
    # independent; the channels of a pixel are treated as fully correlated),
    # pooled over all pixels rather than from the spread of R image means.
    pixels = ref.shape[0] * ref.shape[1]
    ref_sd = np.sqrt(ref_var).mean(axis=-1)
    ref_se = float(np.sqrt((ref_sd**2).sum()) / pixels)
    if n_runs > 1:
        s2 = runs.mean(axis=-1).var(axis=0, ddof=1)
        run_se = float(np.sqrt(s2.sum() / n_runs) / pixels)
    else:
        run_se = float("nan")
    out["mean_ratio"] = float(means.mean() / ref_mean)
    out["mean_ratio_se"] = float(np.hypot(run_se, ref_se) / ref_mean)
    if n_runs < 2:
        return out
    for label, xs, rv in (
        ("pixel", runs, ref_var),
        ("block", np.stack([_blocks(r) for r in runs]), _blocks(ref_var) / BLOCK**2),
    ):
        r = ref if label == "pixel" else _blocks(ref)
        xbar = xs.mean(axis=0)
        s2 = xs.var(axis=0, ddof=1)
        num = np.mean((xbar - r) ** 2)
        den = np.mean(s2 / n_runs + rv)
        # The three channels of a grey scene are nearly the same numbers: count
        # positions, not values, for the standard error.
        count = r.shape[0] * r.shape[1]
        out[f"D_{label}"] = float(num / den) if den > 0 else float("nan")
        out[f"D_{label}_se"] = float(np.sqrt(2.0 / count + 2.0 / (count * (n_runs - 1))))
    return out


def self_test():
    """The agreement statistic accepts an unbiased renderer and rejects a
    mirrored image and a 3% brighter one (run: python3 compare.py)."""
    rng = np.random.default_rng(1)
    h = w = 128
    yy, xx = np.mgrid[0:h, 0:w]
    truth = np.stack([0.2 + 0.5 * xx / w + 0.1 * np.sin(yy / 5.0)] * 3, axis=-1)
    sd = 0.2
    ref = truth + rng.normal(0, sd / 8, truth.shape)
    ref_var = np.full(truth.shape, (sd / 8) ** 2)
    good = [truth + rng.normal(0, sd, truth.shape) for _ in range(4)]
    mirrored = [g[:, ::-1] for g in good]
    bright = [g * 1.03 for g in good]
    a = agreement(good, ref, ref_var)
    b = agreement(mirrored, ref, ref_var)
    c = agreement(bright, ref, ref_var)
    assert abs(a["D_block"] - 1) < 4 * a["D_block_se"], a
    assert b["D_block"] > 1 + 4 * b["D_block_se"], b
    assert c["D_block"] > 1 + 4 * c["D_block_se"], c
    assert abs(mse(good[0], ref, ref_var) - sd**2) < 0.05 * sd**2
    print("compare.py self-test passed:", {k: round(v["D_block"], 3) for k, v in
                                            (("unbiased", a), ("mirrored", b), ("3% bright", c))})


if __name__ == "__main__":
    self_test()
