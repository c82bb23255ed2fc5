//! Passes: an image of N samples per pixel is bitwise the same however the
//! passes are sized and for any thread count, and the same as the
//! tile-at-a-time render's (no film); a crop equals its window of the full
//! render; a time limit stops at the end of a pass with the same sample count
//! in every pixel. Library and binary.

mod common;

use common::{bytes, exr_attribute, run_err, run_ok, tmp_dir};
use std::sync::atomic::{AtomicBool, Ordering};
use voltrace::app::{load_scene, with_threads};
use voltrace::film::Rect;
use voltrace::output::{RenderMetadata, attributes, encode_exr};

use voltrace::render::{self, Controls, Finish, Job, NoProgress, PassSize, Progress, RenderState};
use voltrace::scene::{Overrides, Scene};

fn scene(spp: u32) -> Scene {
    load_scene(
        None,
        &Overrides {
            spp: Some(spp),
            resolution: Some((37, 21)),
            ..Default::default()
        },
    )
    .unwrap()
}

fn run(scene: &Scene, job: Job, pass: PassSize, threads: usize) -> (RenderState, Finish) {
    let mut state = RenderState::new(job, scene.media.len());
    let finish = with_threads(Some(threads), || {
        let mut c = Controls {
            pass_size: pass,
            ..Default::default()
        };
        render::pass::run(scene, &mut state, &mut c, &NoProgress).unwrap()
    })
    .unwrap();
    (state, finish)
}

fn exr_bytes(state: &RenderState, finish: Finish) -> Vec<u8> {
    let out = state.output(finish);
    let meta = RenderMetadata {
        seed: 0,
        spp: state.job.spp,
        render_time_s: f64::NAN,
        setup_time_s: f64::NAN,
        version: "test".into(),
        extra: vec![],
    };
    encode_exr(&out.image, &meta).unwrap()
}

#[test]
fn pass_sizes_and_thread_counts_give_the_same_bytes() {
    let s = scene(16);
    let job = Job::full(&s).unwrap();
    let (one, f) = run(&s, job.clone(), PassSize::Fixed(16), 1);
    assert_eq!(f, Finish::Complete);
    let reference = exr_bytes(&one, f);
    for (pass, threads) in [
        (PassSize::Fixed(1), 2),
        (PassSize::Fixed(7), 3),
        (PassSize::Auto, 2),
        (PassSize::Fixed(5), 1),
    ] {
        let (st, f) = run(&s, job.clone(), pass, threads);
        assert_eq!(f, Finish::Complete);
        assert_eq!(st.film, one.film, "{pass:?}, {threads} threads");
        assert!(
            exr_bytes(&st, f) == reference,
            "{pass:?}, {threads} threads"
        );
        assert_eq!(st.counters.paths, one.counters.paths);
        assert_eq!(st.counters.rays, one.counters.rays);
    }
    // render::render (adaptive passes) gives the same image.
    let out = render::render(&s, &NoProgress);
    assert_eq!(out.image, one.output(Finish::Complete).image);
    // And a different seed does not (the comparison can fail).
    let mut other = scene(16);
    other.settings.seed = 1;
    let (st, _) = run(&other, job, PassSize::Fixed(16), 2);
    assert_ne!(st.film, one.film);
}

#[test]
fn the_tile_at_a_time_render_equals_the_pass_loop() {
    let s = scene(16);
    // A window that cuts tiles and a sample range that is not the whole.
    let crop = Rect {
        x0: 5,
        y0: 3,
        x1: 34,
        y1: 20,
    };
    for job in [
        Job::full(&s).unwrap(),
        Job::new(&s, Some(3..11), Some(crop)).unwrap(),
    ] {
        let (passes, f) = run(&s, job.clone(), PassSize::Fixed(3), 2);
        assert_eq!(f, Finish::Complete);
        let reference = passes.output(f);
        for threads in [1, 2, 3] {
            let out = with_threads(Some(threads), || {
                render::stream::run(&s, &job, None, &NoProgress)
            })
            .unwrap();
            assert_eq!(out.finish, Finish::Complete);
            assert!(out.image == reference.image, "{threads} threads, {job:?}");
            assert_eq!(out.counters, passes.counters, "{threads} threads");
            assert_eq!(out.spp_done, reference.spp_done);
            assert_eq!(out.nonfinite, reference.nonfinite);
            assert_eq!(out.overflow_pixels, reference.overflow_pixels);
        }
    }
    // The comparison can fail: another seed gives another image.
    let mut other = scene(16);
    other.settings.seed = 1;
    let out = render::stream::run(&other, &Job::full(&other).unwrap(), None, &NoProgress);
    assert!(out.image != render::render(&s, &NoProgress).image);
}

/// Sets the interrupt flag once the first tile is done.
struct InterruptAfterFirstTile<'a>(&'a AtomicBool);

impl Progress for InterruptAfterFirstTile<'_> {
    fn advance(&self, n: u64) {
        // (`start_resumed` reports the samples already done as an advance.)
        if n > 0 {
            self.0.store(true, Ordering::Relaxed);
        }
    }
}

#[test]
fn an_interrupted_tile_at_a_time_render_keeps_whole_tiles() {
    let s = scene(8);
    let job = Job::full(&s).unwrap();
    let full = render::render(&s, &NoProgress).image;
    let flag = AtomicBool::new(false);
    let out = with_threads(Some(1), || {
        render::stream::run(&s, &job, Some(&flag), &InterruptAfterFirstTile(&flag))
    })
    .unwrap();
    assert_eq!(out.finish, Finish::Interrupted);
    assert_eq!(out.spp_done, (0, 8));
    let done: Vec<usize> = (0..out.image.len())
        .filter(|&i| out.image.samples[i] > 0)
        .collect();
    // One thread: exactly the first tile (16 x 16 pixels) was rendered, and
    // its pixels are those of the full render.
    assert_eq!(done.len(), 16 * 16);
    for &i in &done {
        assert_eq!(out.image.samples[i], 8);
        assert_eq!(out.image.mean[i], full.mean[i]);
        assert_eq!(out.image.variance[i], full.variance[i]);
    }
    assert_eq!(out.counters.paths, 16 * 16 * 8);
    // Set before the start: nothing is rendered.
    let out = render::stream::run(&s, &job, Some(&flag), &NoProgress);
    assert_eq!((out.finish, out.spp_done), (Finish::Interrupted, (0, 0)));
    assert!(out.image.samples.iter().all(|&n| n == 0));
}

/// The default scene as one 16 x 16 tile at `spp` samples per pixel.
fn one_tile(spp: u32) -> Scene {
    load_scene(
        None,
        &Overrides {
            spp: Some(spp),
            resolution: Some((16, 16)),
            ..Default::default()
        },
    )
    .unwrap()
}

/// Runs `f` on one worker thread while another thread sets `flag` after
/// 0.2 s.
fn interrupted_after_200ms<T: Send>(flag: &AtomicBool, f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|scope| {
        scope.spawn(|| {
            std::thread::sleep(std::time::Duration::from_millis(200));
            flag.store(true, Ordering::Relaxed);
        });
        with_threads(Some(1), f).unwrap()
    })
}

/// The flag is also seen inside a tile: a one-tile render at 2^16 samples
/// per pixel (about 20 s) interrupted 0.2 s in stops with nothing kept,
/// where it used to finish the tile and report a complete render (hostile
/// round 8: a stop 16 s after SIGTERM).
#[test]
fn a_tile_at_a_time_render_stops_inside_a_tile() {
    let s = one_tile(1 << 16);
    let job = Job::full(&s).unwrap();
    let flag = AtomicBool::new(false);
    let out = interrupted_after_200ms(&flag, || {
        render::stream::run(&s, &job, Some(&flag), &NoProgress)
    });
    assert_eq!((out.finish, out.spp_done), (Finish::Interrupted, (0, 0)));
    assert!(out.image.samples.iter().all(|&n| n == 0));
}

/// So is a pass of the whole range (`--samples-per-pass all` with a
/// checkpoint or a part file), which ran its tiles to the end (hostile round
/// 9): the tile stops at a 64-sample boundary and keeps those samples, bit
/// for bit a render of that many.
#[test]
fn a_whole_range_pass_stops_inside_a_tile_and_keeps_its_chunks() {
    let s = one_tile(1 << 16);
    let mut state = RenderState::new(Job::full(&s).unwrap(), s.media.len());
    let flag = AtomicBool::new(false);
    let finish = interrupted_after_200ms(&flag, || {
        let mut c = Controls {
            pass_size: PassSize::Whole,
            interrupt: Some(&flag),
            ..Default::default()
        };
        render::pass::run(&s, &mut state, &mut c, &NoProgress).unwrap()
    });
    let (lo, hi) = state.spp_done();
    assert_eq!(finish, Finish::Interrupted);
    assert!(
        lo == hi && lo > 0 && lo < 1 << 16 && lo % 64 == 0,
        "{lo} {hi}"
    );
    let k = one_tile(lo);
    let (exact, _) = run(&k, Job::full(&k).unwrap(), PassSize::Auto, 1);
    assert_eq!(
        state.output(finish).image.mean,
        exact.output(Finish::Complete).image.mean
    );
}

#[test]
fn a_crop_equals_its_window_of_the_full_render() {
    let s = scene(6);
    let (full, _) = run(&s, Job::full(&s).unwrap(), PassSize::Fixed(3), 2);
    let crop = Rect {
        x0: 5,
        y0: 3,
        x1: 30,
        y1: 20,
    };
    let (part, _) = run(
        &s,
        Job::new(&s, None, Some(crop)).unwrap(),
        PassSize::Fixed(2),
        2,
    );
    for y in 0..crop.height() {
        for x in 0..crop.width() {
            assert_eq!(
                part.film.pixel(x, y),
                full.film.pixel(crop.x0 + x, crop.y0 + y),
                "pixel ({x}, {y}) of the crop"
            );
        }
    }
}

#[test]
fn a_time_limit_stops_at_a_pass_end_with_a_uniform_sample_count() {
    // A ceiling far beyond what 0.3 s can do.
    let s = scene(1 << 20);
    let mut state = RenderState::new(Job::full(&s).unwrap(), s.media.len());
    let finish = with_threads(Some(2), || {
        let mut c = Controls {
            time_limit_s: Some(0.3),
            ..Default::default()
        };
        render::pass::run(&s, &mut state, &mut c, &NoProgress).unwrap()
    })
    .unwrap();
    assert_eq!(finish, Finish::TimeLimit);
    let (lo, hi) = state.spp_done();
    assert_eq!(lo, hi, "tiles have different sample counts");
    assert!((1..1 << 20).contains(&lo));
    let out = state.output(finish);
    assert!(out.image.samples.iter().all(|&n| n == lo));
    // The counts are those of a render at that spp, bit for bit.
    let (exact, _) = run(
        &scene(lo),
        Job::full(&scene(lo)).unwrap(),
        PassSize::Auto,
        2,
    );
    let a = state.output(finish).image;
    let b = exact.output(Finish::Complete).image;
    assert_eq!(a.mean, b.mean);
    assert_eq!(a.variance, b.variance);
}

/// A run interrupted inside a pass leaves tiles one pass ahead; a resumed
/// run under a time limit used to stop after its first, one-sample pass with
/// the counts still unequal (hostile round 8: 439 to 511). Its first pass
/// now brings every tile to the furthest.
#[test]
fn a_time_limit_after_a_mid_pass_interruption_stops_with_equal_counts() {
    let s = scene(64);
    let mut state = RenderState::new(Job::full(&s).unwrap(), s.media.len());
    let flag = AtomicBool::new(false);
    let finish = with_threads(Some(1), || {
        let mut c = Controls {
            pass_size: PassSize::Fixed(4),
            interrupt: Some(&flag),
            ..Default::default()
        };
        render::pass::run(&s, &mut state, &mut c, &InterruptAfterFirstTile(&flag)).unwrap()
    })
    .unwrap();
    assert_eq!((finish, state.spp_done()), (Finish::Interrupted, (0, 4)));
    let finish = with_threads(Some(1), || {
        let mut c = Controls {
            pass_size: PassSize::Fixed(1),
            time_limit_s: Some(1e-9),
            ..Default::default()
        };
        render::pass::run(&s, &mut state, &mut c, &NoProgress).unwrap()
    })
    .unwrap();
    assert_eq!((finish, state.spp_done()), (Finish::TimeLimit, (4, 4)));
    let (exact, _) = run(&scene(4), Job::full(&scene(4)).unwrap(), PassSize::Auto, 1);
    assert_eq!(
        state.output(finish).image.mean,
        exact.output(Finish::Complete).image.mean
    );
}

#[test]
fn the_binary_writes_the_same_file_for_any_pass_size_and_thread_count() {
    let d = tmp_dir("passes_cli");
    let base = [
        "render",
        "--resolution",
        "33,17",
        "--spp",
        "12",
        "-q",
        "--no-timings",
    ];
    let mut files = Vec::new();
    // "" is the default (tile at a time, like "all").
    for (i, (pass, threads)) in [
        ("12", "1"),
        ("1", "2"),
        ("7", "3"),
        ("auto", "2"),
        ("all", "3"),
        ("", "2"),
    ]
    .iter()
    .enumerate()
    {
        let name = format!("p{i}.exr");
        let mut args = base.to_vec();
        if !pass.is_empty() {
            args.extend(["--samples-per-pass", pass]);
        }
        args.extend(["--threads", threads, "--out", &name]);
        run_ok(&d, &args);
        files.push(bytes(&d.join(&name)));
    }
    for f in &files[1..] {
        assert!(
            *f == files[0],
            "EXR files differ between pass sizes or thread counts"
        );
    }
    assert_eq!(
        exr_attribute(&d.join("p0.exr"), attributes::RENDER_TIME),
        None
    );
}

#[test]
fn the_binary_records_a_time_limit_in_the_header() {
    let d = tmp_dir("time_limit_cli");
    run_ok(
        &d,
        &[
            "render",
            "--resolution",
            "24,16",
            "--spp",
            "1000000",
            "--time-limit",
            "0.5",
            "-q",
            "--out",
            "t.exr",
        ],
    );
    let p = d.join("t.exr");
    let reached = exr_attribute(&p, attributes::SPP_REACHED).unwrap();
    assert_eq!(
        exr_attribute(&p, attributes::SPP_REACHED_MAX).unwrap(),
        reached
    );
    assert_eq!(exr_attribute(&p, attributes::STATUS).unwrap(), "time_limit");
    assert_eq!(exr_attribute(&p, attributes::TIME_LIMIT).unwrap(), "0.5");
    assert_eq!(exr_attribute(&p, attributes::SPP).unwrap(), "1000000");
    assert!(exr_attribute(&p, attributes::RENDER_TIME).is_some());
    assert!(exr_attribute(&p, attributes::SETUP_TIME).is_some());
    let n: u32 = reached.parse().unwrap();
    let (im, _) = voltrace::output::read_exr(&p).unwrap();
    assert!(n >= 1 && im.samples.iter().all(|&s| s == n));
}

#[test]
fn json_progress_is_one_line_per_pass() {
    let d = tmp_dir("json_progress");
    let err = run_ok(
        &d,
        &[
            "render",
            "--resolution",
            "16,12",
            "--spp",
            "9",
            "--samples-per-pass",
            "4",
            "--progress",
            "json",
            "--out",
            "j.exr",
        ],
    );
    let lines: Vec<serde_json::Value> = err
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let passes: Vec<&serde_json::Value> = lines.iter().filter(|v| v["event"] == "pass").collect();
    assert_eq!(passes.len(), 3, "{err}");
    assert_eq!(passes[2]["spp_done"], 9);
    assert_eq!(passes[1]["samples"], serde_json::json!([4, 8]));
    assert!(passes[2]["rel_stderr"].as_f64().unwrap() > 0.0);
    assert!(passes[2]["elapsed_s"].as_f64().unwrap() > 0.0);
    assert_eq!(lines.first().unwrap()["event"], "start");
    assert_eq!(lines.last().unwrap()["event"], "finish");
}

/// The ray marcher with a time limit is refused, from the flag and from the
/// scene file, naming the one that set it, and nothing is written (hostile
/// round 14c F14: a time limit stopped its pass loop part-way through the
/// sub-pixel grid and wrote that image without a word). `--time-limit none`
/// switches the file's limit off and the render goes through.
#[test]
fn the_ray_marcher_refuses_a_time_limit() {
    let d = tmp_dir("raymarch_time_limit");
    let base = [
        "render",
        "--integrator",
        "raymarch",
        "--resolution",
        "8,8",
        "-q",
    ];
    let with = |extra: &[&'static str]| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(extra);
        a
    };
    let e = run_err(&d, &with(&["--time-limit", "1e-9", "--out", "a.exr"]));
    assert!(
        e.contains("--time-limit 0.000000001") || e.contains("--time-limit 1e-9"),
        "{e}"
    );
    assert!(e.contains("ray marcher"), "{e}");
    assert!(!d.join("a.exr").exists() && !d.join("a.png").exists());
    let scene = d.join("limited.toml");
    std::fs::write(
        &scene,
        "[render]\nwidth = 8\nheight = 8\ntime_limit = 1e-9\nintegrator = \"raymarch\"\n\
         [camera]\nfrom = [0.0, 0.0, 3.0]\nat = [0.0, 0.0, 0.0]\n\
         [[lights]]\ntype = \"environment\"\nradiance = 1.0\n",
    )
    .unwrap();
    let s = scene.to_str().unwrap();
    let e = run_err(&d, &["render", s, "-q", "--out", "b.exr"]);
    assert!(e.contains("render.time_limit = "), "{e}");
    assert!(e.contains("limited.toml"), "{e}");
    assert!(!d.join("b.exr").exists());
    run_ok(
        &d,
        &["render", s, "-q", "--time-limit", "none", "--out", "c.exr"],
    );
    assert!(d.join("c.exr").exists());
}
