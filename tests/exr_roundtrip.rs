//! EXR and PNG output: bitwise round trip, attributes, atomic writes.

use std::path::{Path, PathBuf};

use voltrace::film::{Film, Image};
use voltrace::math::Vec3;
use voltrace::output::{
    RenderMetadata, attributes, preview_path, read_exr, write_exr, write_png_preview,
};

fn dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("exr")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn leftovers(d: &Path) -> Vec<String> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect()
}

/// A 7x5 image with awkward values: subnormals, negative zero, huge, tiny.
fn image() -> Image {
    let mut f = Film::new(7, 5);
    for y in 0..5 {
        for x in 0..7 {
            for s in 0..(x + y) {
                let v = (x * 31 + y * 17 + s * 7) as f32;
                f.add(
                    x,
                    y,
                    Vec3::new(v.sin() * 1e3, (v * 0.1).cos(), 1e-3 / (1.0 + v)),
                );
            }
        }
    }
    f.add(3, 2, Vec3::NAN);
    let mut im = f.to_image();
    im.mean[0] = [f32::MIN_POSITIVE / 8.0, -0.0, 3.0e38];
    im.variance[1] = [1e-30, 0.0, 7.5];
    im
}

fn meta() -> RenderMetadata {
    RenderMetadata {
        seed: u64::MAX - 5,
        spp: 64,
        render_time_s: 12.5,
        setup_time_s: 0.25,
        version: "0.1.0".into(),
        extra: vec![
            ("integrator".into(), "volpath".into()),
            ("scene".into(), "scenes/fog box.toml".into()),
        ],
    }
}

#[test]
fn exr_round_trip_is_bitwise() {
    let d = dir("round_trip");
    let path = d.join("render.exr");
    let im = image();
    write_exr(&path, &im, &meta()).unwrap();
    let (back, attrs) = read_exr(&path).unwrap();
    assert_eq!((back.width, back.height), (7, 5));
    let bits = |v: &Vec<[f32; 3]>| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back.mean), bits(&im.mean));
    assert_eq!(bits(&back.variance), bits(&im.variance));
    assert_eq!(back.samples, im.samples);
    assert_eq!(back.nonfinite, im.nonfinite);
    assert_eq!(back.pixel_nonfinite(3, 2), 1);
    let get = |k: &str| {
        attrs
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| v.clone())
            .unwrap_or_else(|| panic!("attribute {k} missing: {attrs:?}"))
    };
    assert_eq!(get(attributes::SEED), (u64::MAX - 5).to_string());
    assert_eq!(get(attributes::SPP), "64");
    assert_eq!(get(attributes::RENDER_TIME).parse::<f64>().unwrap(), 12.5);
    assert_eq!(get(attributes::SETUP_TIME).parse::<f64>().unwrap(), 0.25);
    assert_eq!(get(attributes::VERSION), "0.1.0");
    assert_eq!(get("voltrace.integrator"), "volpath");
    assert_eq!(get("voltrace.scene"), "scenes/fog box.toml");
    assert_eq!(get(attributes::SOFTWARE), "voltrace 0.1.0");
    assert!(leftovers(&d).is_empty());
}

#[test]
fn plain_rgba_exr_reads_with_zero_statistics() {
    let d = dir("plain");
    let path = d.join("other.exr");
    // Written by exr's own RGBA convenience API (as another program would),
    // with f16 samples.
    exr::prelude::write_rgba_file(&path, 4, 3, |x, y| {
        let v = exr::prelude::f16::from_f32((x + 10 * y) as f32 * 0.5);
        (v, v, v, exr::prelude::f16::ONE)
    })
    .unwrap();
    let (im, _) = read_exr(&path).unwrap();
    assert_eq!((im.width, im.height), (4, 3));
    assert_eq!(im.pixel(3, 2), [11.5; 3]);
    assert!(im.variance.iter().flatten().all(|&v| v == 0.0));
    assert!(im.samples.iter().all(|&n| n == 0));
}

#[test]
fn write_into_missing_directory_fails_cleanly() {
    let d = dir("missing");
    let path = d.join("no/such/dir/render.exr");
    let e = write_exr(&path, &image(), &meta()).unwrap_err().to_string();
    assert!(
        e.contains("render.exr") && e.contains("does not exist"),
        "{e}"
    );
    assert!(leftovers(&d).is_empty());
    let e = write_png_preview(&path.with_extension("png"), &image(), 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not exist"), "{e}");
}

#[test]
fn failed_write_keeps_existing_file() {
    let d = dir("keep");
    let path = d.join("render.exr");
    let good = image();
    write_exr(&path, &good, &meta()).unwrap();
    let before = std::fs::read(&path).unwrap();
    // Inconsistent sizes: rejected before anything touches the disk.
    let mut bad = image();
    bad.variance.pop();
    let e = write_exr(&path, &bad, &meta()).unwrap_err().to_string();
    assert!(e.contains("render.exr") && e.contains("variance"), "{e}");
    // A reserved extra key is rejected too.
    let mut m = meta();
    m.extra.push(("spp".into(), "1".into()));
    assert!(write_exr(&path, &good, &m).is_err());
    // A failure after the temporary file exists: the destination is a
    // non-empty directory, so the final rename fails.
    let blocked = d.join("blocked.exr");
    std::fs::create_dir_all(blocked.join("child")).unwrap();
    assert!(write_exr(&blocked, &good, &meta()).is_err());
    assert!(blocked.join("child").is_dir());
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
}

#[test]
fn png_preview_decodes_with_right_size() {
    let d = dir("png");
    let exr_path = d.join("render.exr");
    let path = preview_path(&exr_path);
    assert_eq!(path, d.join("render.png"));
    let mut im = Image::new(6, 4);
    im.mean[0] = [f32::NAN, f32::INFINITY, -1.0];
    im.mean[1] = [0.18, 0.5, 1.0];
    write_png_preview(&path, &im, 0.0).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (6, 4));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(&buf[0..3], &[0, 255, 0]);
    assert_eq!(&buf[3..6], &[118, 188, 255]);
    // One stop up doubles the linear value.
    write_png_preview(&path, &im, 1.0).unwrap();
    assert!(leftovers(&d).is_empty());
    assert!(write_png_preview(&path, &im, f32::NAN).is_err());
}

/// A large image (hundreds of compressed 64x64 tiles) encodes to the same
/// bytes every time: the tiles are written in increasing order, not in the
/// order the exr crate's parallel compressor finishes them.
#[test]
fn large_exr_encodes_to_the_same_bytes_every_time() {
    let (w, h) = (1024u32, 768u32);
    let mut im = Image::new(w, h);
    for (i, p) in im.mean.iter_mut().enumerate() {
        // Tiles of very different compressibility finish at different times.
        let t = (i as u32 % w) / 64 + (i as u32 / w) / 64;
        *p = if t % 3 == 0 {
            [0.5; 3]
        } else {
            let v = ((i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 40) as f32;
            [v, v * 0.5, v * 0.25]
        };
    }
    let first = voltrace::output::encode_exr(&im, &meta()).unwrap();
    for _ in 0..6 {
        assert!(
            voltrace::output::encode_exr(&im, &meta()).unwrap() == first,
            "the EXR bytes changed between two encodings of the same image"
        );
    }
}

/// The file is encoded block by block straight into the temporary file and
/// its header sorted there, reading the header back (in 64 KiB steps): the
/// same bytes as the in-memory encoding, also for a header longer than one
/// step, and the same header order whatever the insertion order.
#[test]
fn the_streamed_file_equals_the_in_memory_encoding() {
    let d = dir("streamed");
    let im = image();
    let mut long = meta();
    // Attributes that make the header about 150 KiB, in an order the sort
    // must change.
    for k in ["zz", "mm", "aa"] {
        long.extra.push((k.into(), "x".repeat(50_000)));
    }
    for (i, m) in [meta(), long].iter().enumerate() {
        let p = d.join(format!("s{i}.exr"));
        write_exr(&p, &im, m).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert!(
            bytes == voltrace::output::encode_exr(&im, m).unwrap(),
            "{i}"
        );
        let (back, attrs) = read_exr(&p).unwrap();
        assert_eq!(back, im);
        let names: Vec<&String> = attrs.iter().map(|(k, _)| k).collect();
        assert!(names.is_sorted());
        if i == 1 {
            assert!(bytes.len() > 150_000);
            // The header's attribute names come sorted in the file itself.
            let at = |k: &str| {
                bytes
                    .windows(k.len())
                    .position(|w| w == k.as_bytes())
                    .unwrap()
            };
            assert!(at("voltrace.aa") < at("voltrace.mm") && at("voltrace.mm") < at("voltrace.zz"));
        }
    }
    assert!(leftovers(&d).is_empty());
}

#[test]
fn nan_times_leave_the_timing_attributes_out() {
    let d = dir("no_timings");
    let path = d.join("render.exr");
    let mut m = meta();
    m.render_time_s = f64::NAN;
    m.setup_time_s = f64::NAN;
    write_exr(&path, &image(), &m).unwrap();
    let (_, attrs) = read_exr(&path).unwrap();
    assert!(
        !attrs
            .iter()
            .any(|(k, _)| k == attributes::RENDER_TIME || k == attributes::SETUP_TIME)
    );
    assert!(attrs.iter().any(|(k, _)| k == attributes::SEED));
}

/// An input EXR whose variance layer is negative or NaN, or whose counts are
/// not whole numbers >= 0, is refused naming the channel and the pixel: they
/// went into z-scores and error bars as numbers (a negative variance read
/// as a tighter error bar; a count of -3 as 0).
#[test]
fn an_exr_with_a_negative_variance_or_a_broken_count_is_refused() {
    let d = dir("bad_layers");
    for (value, shown) in [(-1.0f32, "-1"), (f32::NAN, "NaN")] {
        let path = d.join("bad.exr");
        let mut im = image();
        im.variance[7 + 2] = [0.0, value, 0.0];
        write_exr(&path, &im, &meta()).unwrap();
        let e = read_exr(&path).map(|_| ()).unwrap_err().to_string();
        assert!(
            e.contains("bad.exr")
                && e.contains("variance.G")
                && e.contains("(2, 1)")
                && e.contains(shown),
            "{e}"
        );
    }
    // Counts, written straight with the exr crate: -3, 2.5, NaN.
    use exr::prelude::*;
    for (value, shown) in [(-3.0f32, "-3"), (2.5, "2.5"), (f32::NAN, "NaN")] {
        let path = d.join("counts.exr");
        let (w, h) = (4usize, 3usize);
        let plane = |v: f32| FlatSamples::F32(vec![v; w * h]);
        let mut samples = vec![4.0f32; w * h];
        samples[5] = value;
        let channels = AnyChannels::sort(
            vec![
                AnyChannel::new("R", plane(0.5)),
                AnyChannel::new("G", plane(0.5)),
                AnyChannel::new("B", plane(0.5)),
                AnyChannel::new("samples", FlatSamples::F32(samples)),
            ]
            .into(),
        );
        exr::prelude::Image::from_channels((w, h), channels)
            .write()
            .to_file(&path)
            .unwrap();
        let e = read_exr(&path).map(|_| ()).unwrap_err().to_string();
        assert!(
            e.contains("'samples'") && e.contains("(1, 1)") && e.contains(shown),
            "{e}"
        );
    }
    // A variance layer without one of its channels (round 15 F08: the
    // missing one read as 0). Without any, it is an image without a layer.
    for (layer, refused) in [(&["variance.R", "variance.B"][..], true), (&[][..], false)] {
        let path = d.join("partial_layer.exr");
        let (w, h) = (4usize, 3usize);
        let plane = |v: f32| FlatSamples::F32(vec![v; w * h]);
        let mut list = vec![
            AnyChannel::new("R", plane(0.5)),
            AnyChannel::new("G", plane(0.5)),
            AnyChannel::new("B", plane(0.5)),
        ];
        list.extend(layer.iter().map(|&c| AnyChannel::new(c, plane(0.01))));
        exr::prelude::Image::from_channels((w, h), AnyChannels::sort(list.into()))
            .write()
            .to_file(&path)
            .unwrap();
        match read_exr(&path) {
            Err(e) => assert!(refused && e.to_string().contains("'variance.G'"), "{e}"),
            Ok(_) => assert!(!refused, "a layer without variance.G was read"),
        }
    }
}
