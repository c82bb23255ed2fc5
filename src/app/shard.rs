//! `--shard I/N` and `--shard auto`: which share of a render's sample range
//! this task takes, from the command line or from the scheduler's
//! environment. Scheduler glue only; the arithmetic of the share is
//! [`crate::render::job::shard_range`].
//!
//! - `--shard I/N`: task `I` of `N`, `I` counted from 0.
//! - `--shard auto`: a Slurm job array task. The index is
//!   `(SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN) / SLURM_ARRAY_TASK_STEP`
//!   (so `--array=1-8` and `--array=0-14:2` work as well as `--array=0-7`)
//!   and the count `SLURM_ARRAY_TASK_COUNT`.
//! - `--shard auto/N`: as `auto`, with the count given: required for a
//!   Kubernetes Indexed Job, whose pods only get `JOB_COMPLETION_INDEX`
//!   (from 0; pass the Job's `completions` as `N`). Under Slurm, `N` must
//!   equal `SLURM_ARRAY_TASK_COUNT`.

/// A `--shard` value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShardSpec {
    /// `I/N`.
    Explicit {
        /// Task index, from 0.
        index: u32,
        /// Number of tasks.
        count: u32,
    },
    /// `auto` or `auto/N`.
    Auto {
        /// The count, if given.
        count: Option<u32>,
    },
}

impl ShardSpec {
    /// Parses `I/N`, `auto` or `auto/N`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let bad = || format!("expected I/N (0 <= I < N), auto or auto/N, got {s:?}");
        let count = |n: &str| -> Result<u32, String> {
            match n.trim().parse::<u32>() {
                Ok(n) if n >= 1 => Ok(n),
                _ => Err(bad()),
            }
        };
        if s == "auto" {
            return Ok(Self::Auto { count: None });
        }
        let (a, b) = s.split_once('/').ok_or_else(bad)?;
        if a == "auto" {
            return Ok(Self::Auto {
                count: Some(count(b)?),
            });
        }
        let index = a.trim().parse::<u32>().map_err(|_| bad())?;
        let count = count(b)?;
        if index >= count {
            return Err(format!(
                "shard {index}/{count}: the index must be below the count (indices start at 0)"
            ));
        }
        Ok(Self::Explicit { index, count })
    }

    /// `(index, count)`, reading the environment through `env` for `auto`.
    pub fn resolve(&self, env: &dyn Fn(&str) -> Option<String>) -> Result<(u32, u32), String> {
        let given = match *self {
            Self::Explicit { index, count } => return Ok((index, count)),
            Self::Auto { count } => count,
        };
        let num = |name: &str| -> Result<Option<u64>, String> {
            match env(name) {
                None => Ok(None),
                Some(v) => v.trim().parse::<u64>().map(Some).map_err(|_| {
                    format!("--shard auto: {name} = {v:?} is not a non-negative integer")
                }),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let count = num("SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
                "--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not"
                    .to_string()
            })?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            if id < min || (id - min) % step != 0 {
                return Err(format!(
                    "--shard auto: SLURM_ARRAY_TASK_ID = {id} is not on the array's grid \
                     (min {min}, step {step})"
                ));
            }
            let index = (id - min) / step;
            if index >= count {
                return Err(format!(
                    "--shard auto: task index {index} (from SLURM_ARRAY_TASK_ID = {id}) is not \
                     below SLURM_ARRAY_TASK_COUNT = {count}"
                ));
            }
            if let Some(n) = given
                && n as u64 != count
            {
                return Err(format!(
                    "--shard auto/{n}: SLURM_ARRAY_TASK_COUNT = {count} differs"
                ));
            }
            let count = u32::try_from(count).map_err(|_| "--shard auto: too many tasks")?;
            return Ok((index as u32, count));
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = given.ok_or_else(|| {
                "--shard auto: JOB_COMPLETION_INDEX is set but a Kubernetes Indexed Job does \
                 not say how many tasks there are: use --shard auto/N with N = the Job's \
                 completions"
                    .to_string()
            })?;
            if index >= count as u64 {
                return Err(format!(
                    "--shard auto/{count}: JOB_COMPLETION_INDEX = {index} is not below {count}"
                ));
            }
            return Ok((index as u32, count));
        }
        Err("--shard auto: no scheduler task index in the environment \
             (SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX); use --shard I/N by hand"
            .into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn parses_explicit_and_auto() {
        assert_eq!(
            ShardSpec::parse("3/8"),
            Ok(ShardSpec::Explicit { index: 3, count: 8 })
        );
        assert_eq!(
            ShardSpec::parse("auto"),
            Ok(ShardSpec::Auto { count: None })
        );
        assert_eq!(
            ShardSpec::parse("auto/4"),
            Ok(ShardSpec::Auto { count: Some(4) })
        );
        for bad in ["8/8", "1/0", "x/2", "3", "auto/0", "-1/4"] {
            assert!(ShardSpec::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn slurm_arrays_with_offsets_and_steps() {
        let auto = ShardSpec::Auto { count: None };
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
        ]);
        assert_eq!(auto.resolve(&e), Ok((5, 8)));
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "8"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ]);
        assert_eq!(auto.resolve(&e), Ok((7, 8)));
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "6"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ]);
        assert_eq!(auto.resolve(&e), Ok((3, 4)));
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "6"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert!(auto.resolve(&e).is_err());
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert!(ShardSpec::Auto { count: Some(5) }.resolve(&e).is_err());
        assert_eq!(ShardSpec::Auto { count: Some(4) }.resolve(&e), Ok((1, 4)));
    }

    #[test]
    fn kubernetes_needs_the_count() {
        let e = env(&[("JOB_COMPLETION_INDEX", "2")]);
        assert!(ShardSpec::Auto { count: None }.resolve(&e).is_err());
        assert_eq!(ShardSpec::Auto { count: Some(3) }.resolve(&e), Ok((2, 3)));
        assert!(ShardSpec::Auto { count: Some(2) }.resolve(&e).is_err());
        assert!(ShardSpec::Auto { count: None }.resolve(&env(&[])).is_err());
        assert_eq!(
            ShardSpec::Explicit { index: 1, count: 2 }.resolve(&env(&[])),
            Ok((1, 2))
        );
    }
}
