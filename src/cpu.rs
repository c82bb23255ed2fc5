//! The CPU features this build was compiled for, checked against the CPU it
//! runs on.
//!
//! `.cargo/config.toml` compiles x86-64 builds for `x86-64-v3` (AVX2, FMA and
//! the bit-manipulation sets). Such a binary on an older CPU would die of an
//! illegal instruction somewhere in the render; [`missing_features`] lets the
//! command line stop first with an error that says what is missing and how to
//! build for this CPU instead.

/// The instruction-set extensions this binary was compiled to use that the
/// running CPU does not have (empty when it can run; always empty off x86-64).
pub fn missing_features() -> Vec<&'static str> {
    #[allow(unused_mut)]
    let mut missing = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! check {
            ($($feature:tt),*) => {$(
                if cfg!(target_feature = $feature) && !std::is_x86_feature_detected!($feature) {
                    missing.push($feature);
                }
            )*};
        }
        check!(
            "sse3",
            "ssse3",
            "sse4.1",
            "sse4.2",
            "popcnt",
            "cmpxchg16b",
            "avx",
            "avx2",
            "fma",
            "bmi1",
            "bmi2",
            "f16c",
            "lzcnt",
            "movbe",
            "xsave",
            "avx512f",
            "avx512bw",
            "avx512cd",
            "avx512dq",
            "avx512vl"
        );
    }
    missing
}

/// The error for a CPU that lacks `missing`: what it lacks, and the command
/// that builds a binary this CPU can run.
pub fn unsupported_message(missing: &[&str]) -> String {
    format!(
        "this voltrace binary was compiled for CPU features this CPU lacks ({}); \
         build one for this CPU with `RUSTFLAGS=\"-C target-cpu=native\" cargo build --release` \
         (or `-C target-cpu=x86-64` for any x86-64 CPU)",
        missing.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_test_machine_runs_this_build() {
        // The tests themselves are built with the same flags and are running,
        // so nothing the build uses can be missing here.
        assert_eq!(missing_features(), Vec::<&str>::new());
    }

    #[test]
    fn the_message_names_the_features_and_the_fix() {
        let m = unsupported_message(&["avx2", "fma"]);
        assert!(m.contains("(avx2, fma)"), "{m}");
        assert!(m.contains("target-cpu=native"), "{m}");
    }
}
