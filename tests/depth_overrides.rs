//! `render.single_scattering` is `render.max_depth = 1` spelled differently.
//! A flag of either kind overrides both keys of the file; a contradiction
//! within the file, or within the flags, is refused. Hostile round 14c F2:
//! the file's `single_scattering = true` silently beat `--max-depth 5`
//! (the image was the depth-1 one, 0.187 where depth 5 is 0.464), and
//! `single_scattering = true` with `max_depth = 5` loaded without a word.

mod common;

use voltrace::scene::{Overrides, build};

fn depth(file_keys: &str, ov: &Overrides) -> Result<Option<u32>, String> {
    let text = format!(
        "[render]\nwidth = 2\nheight = 2\n{file_keys}\n[camera]\nfrom = [0, 0, 4]\nat = [0, 0, 0]\nfov = 40\n"
    );
    build::from_str(
        &text,
        &common::scenes_dir(),
        std::path::Path::new("d.toml"),
        ov,
    )
    .map(|s| s.settings.max_depth)
    .map_err(|e| e.to_string())
}

fn flags(max_depth: Option<Option<u32>>, single: bool) -> Overrides {
    Overrides {
        max_depth,
        single_scattering: single.then_some(true),
        ..Overrides::default()
    }
}

#[test]
fn depth_flags_override_either_file_key_and_contradictions_are_refused() {
    let none = Overrides::default();
    assert_eq!(depth("", &none), Ok(Some(build::DEFAULT_MAX_DEPTH)));
    assert_eq!(depth("max_depth = 5", &none), Ok(Some(5)));
    assert_eq!(depth("max_depth = \"unlimited\"", &none), Ok(None));
    assert_eq!(depth("single_scattering = true", &none), Ok(Some(1)));
    assert_eq!(
        depth("single_scattering = true\nmax_depth = 1", &none),
        Ok(Some(1))
    );
    // The flags override the file, whichever key it used.
    for file in ["single_scattering = true", "max_depth = 3", ""] {
        assert_eq!(
            depth(file, &flags(Some(Some(5)), false)),
            Ok(Some(5)),
            "{file}"
        );
        assert_eq!(depth(file, &flags(Some(None), false)), Ok(None), "{file}");
        assert_eq!(depth(file, &flags(None, true)), Ok(Some(1)), "{file}");
    }
    // Contradictions.
    let e = depth("single_scattering = true\nmax_depth = 5", &none).unwrap_err();
    assert!(
        e.contains("render.single_scattering") && e.contains("max_depth = 5"),
        "{e}"
    );
    let e = depth("single_scattering = true\nmax_depth = \"unlimited\"", &none).unwrap_err();
    assert!(e.contains("contradicts"), "{e}");
    let e = depth("", &flags(Some(Some(5)), true)).unwrap_err();
    assert!(
        e.contains("--max-depth") && e.contains("--single-scattering"),
        "{e}"
    );
    assert_eq!(depth("", &flags(Some(Some(1)), true)), Ok(Some(1)));
}
