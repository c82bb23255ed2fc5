//! Scene description of a phase function: the serde type read from a medium's
//! `phase` table, apart from the runtime [`PhaseFunction`] it builds into.
//!
//! ```toml
//! phase = { type = "isotropic" }                 # the default when omitted
//! phase = { type = "rayleigh" }
//! phase = { type = "hg", g = 0.7 }               # Henyey-Greenstein, g in (-1, 1)
//! phase = { type = "schlick", k = 0.6 }          # physical form, k in (-1, 1), k > 0 forward
//! phase = { type = "schlick", g = 0.7 }          # k = 1.5 g - 0.5 g^3 (mean cosine != g!)
//! phase = { type = "double-hg", g1 = 0.8, g2 = -0.3, weight = 0.7 }  # weight of g1, in [0, 1]
//! phase = { type = "mix", components = [
//!     { weight = 0.7, type = "hg", g = 0.8 },
//!     { weight = 0.3, type = "hg", g = -0.3 },
//! ] }
//! ```
//!
//! `g` and `k` are dimensionless; `g` is the mean cosine (`g > 0` forward). As
//! in Mitsuba 3, values with `|g| >= 1` or `|k| >= 1` are **rejected** at load
//! with a [`KeyError`] (`media.fog.phase.g = 1.2: must be in (-1, 1)`); values
//! inside the interval are used as given. Mixture weights must be >= 0 (at least
//! one positive) and are normalised; mixtures cannot be nested. Unknown keys are
//! rejected by serde (`deny_unknown_fields`).

use crate::error::KeyError;
use crate::phase::{HenyeyGreenstein, Lobe, ParamError, PhaseFunction, Rayleigh};
use crate::scene::de::{self, NoKeys, Variant};
use crate::scene::key_path::Segment;
use crate::scene::limits;
use serde::{Deserialize, Deserializer};

/// A phase function as written in a scene file (`type = ...` plus parameters).
#[derive(Clone, Debug, PartialEq)]
pub enum PhaseDesc {
    /// `{ type = "isotropic" }`: 1 / (4 pi). The default.
    Isotropic(NoKeys),
    /// `{ type = "rayleigh" }`: 3 / (16 pi) (1 + mu^2).
    Rayleigh(NoKeys),
    /// `{ type = "hg", g = 0.7 }` (alias `"henyey-greenstein"`): Henyey-Greenstein.
    HenyeyGreenstein(HgDesc),
    /// `{ type = "schlick", k = 0.6 }` or `{ type = "schlick", g = 0.7 }`
    /// (exactly one of the two).
    Schlick(SchlickDesc),
    /// `{ type = "double-hg", g1, g2, weight }`: `weight HG(g1) + (1 - weight)
    /// HG(g2)`.
    DoubleHg(DoubleHgDesc),
    /// `{ type = "mix", components = [...] }` (alias `"mixture"`): a weighted
    /// sum of single models.
    Mix(MixDesc),
}

impl<'de> Deserialize<'de> for PhaseDesc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const VARIANTS: &[Variant<PhaseDesc>] = &[
            (&["isotropic"], |t| de::fields(t).map(PhaseDesc::Isotropic)),
            (&["rayleigh"], |t| de::fields(t).map(PhaseDesc::Rayleigh)),
            (&["hg", "henyey-greenstein"], |t| {
                de::fields(t).map(PhaseDesc::HenyeyGreenstein)
            }),
            (&["schlick"], |t| de::fields(t).map(PhaseDesc::Schlick)),
            (&["double-hg"], |t| de::fields(t).map(PhaseDesc::DoubleHg)),
            (&["mix", "mixture"], |t| de::fields(t).map(PhaseDesc::Mix)),
        ];
        de::tagged(d, "phase function", VARIANTS)
    }
}

/// `type = "hg"`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HgDesc {
    /// Mean cosine, dimensionless, in (-1, 1) (f64: as written; the lobe
    /// keeps `1 -+ g` to f32 precision, [`HenyeyGreenstein::new`]).
    pub g: f64,
}

/// `type = "schlick"`: exactly one of `k` and `g`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SchlickDesc {
    /// Schlick's parameter in the physical form, in (-1, 1).
    pub k: Option<f64>,
    /// A Henyey-Greenstein mean cosine mapped by `k = 1.5 g - 0.5 g^3`.
    pub g: Option<f64>,
}

/// `type = "double-hg"`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DoubleHgDesc {
    /// Mean cosine of the first lobe, in (-1, 1).
    pub g1: f64,
    /// Mean cosine of the second lobe, in (-1, 1).
    pub g2: f64,
    /// Weight of the first lobe, in [0, 1].
    pub weight: f32,
}

/// `type = "mix"`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MixDesc {
    /// The weighted components.
    pub components: Vec<ComponentDesc>,
}

impl Default for PhaseDesc {
    /// Isotropic, used when a medium omits `phase`.
    fn default() -> Self {
        PhaseDesc::Isotropic(NoKeys {})
    }
}

/// One component of a mixture: `{ weight = 0.7, type = "hg", g = 0.8 }`.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentDesc {
    /// Non-negative weight (normalised over the components).
    pub weight: f32,
    /// The component's model (any but a mixture).
    pub phase: PhaseDesc,
}

impl<'de> Deserialize<'de> for ComponentDesc {
    /// The `weight` key, then the rest of the table as a [`PhaseDesc`].
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let weight_key = [Segment::Key("weight".into())];
        let toml::Value::Table(mut table) = toml::Value::deserialize(d)? else {
            return Err(de::nested(
                &[],
                "expected a table { weight = w, type = ... }",
            ));
        };
        let weight = match table.remove("weight") {
            Some(toml::Value::Float(w)) => w as f32,
            Some(toml::Value::Integer(w)) => w as f32,
            Some(_) => return Err(de::nested(&weight_key, "expected a number >= 0")),
            None => {
                return Err(de::nested(
                    &weight_key,
                    "missing: every mixture component needs a weight",
                ));
            }
        };
        let phase = PhaseDesc::deserialize(toml::Value::Table(table))
            .map_err(|e| serde::de::Error::custom(e.message()))?;
        Ok(Self { weight, phase })
    }
}

/// A [`ParamError`] under the key prefix `key`.
fn key_error(key: &str, e: ParamError) -> KeyError {
    KeyError::new(format!("{key}.{}", e.key()), e.value, e.problem)
}

impl PhaseDesc {
    /// Builds the runtime phase function. `key` is the key path of this table,
    /// e.g. `media.fog.phase`, used in the errors
    /// (`media.fog.phase.components[1].weight = -1: must be >= 0`).
    pub fn build(&self, key: &str) -> Result<PhaseFunction, KeyError> {
        let err = |e| key_error(key, e);
        match self {
            PhaseDesc::Isotropic(_) => Ok(PhaseFunction::isotropic()),
            PhaseDesc::Rayleigh(_) => Ok(PhaseFunction::Rayleigh(Rayleigh)),
            PhaseDesc::HenyeyGreenstein(HgDesc { g }) => {
                PhaseFunction::henyey_greenstein(*g).map_err(err)
            }
            PhaseDesc::Schlick(SchlickDesc { k, g }) => match (k, g) {
                (Some(k), None) => PhaseFunction::schlick(*k).map_err(err),
                (None, Some(g)) => PhaseFunction::schlick_from_g(*g).map_err(err),
                _ => Err(KeyError::new(
                    key,
                    "",
                    "schlick needs exactly one of `k` or `g`",
                )),
            },
            PhaseDesc::DoubleHg(DoubleHgDesc { g1, g2, weight }) => {
                let lobe = |name: &'static str, g: f64| {
                    HenyeyGreenstein::new(g)
                        .map(Lobe::HenyeyGreenstein)
                        .map_err(|e| KeyError::new(format!("{key}.{name}"), e.value, e.problem))
                };
                let (a, b) = (lobe("g1", *g1)?, lobe("g2", *g2)?);
                if !(0.0..=1.0).contains(weight) {
                    return Err(KeyError::new(
                        format!("{key}.weight"),
                        weight,
                        "must be in [0, 1]",
                    ));
                }
                PhaseFunction::mixture(&[(*weight, a), (1.0 - *weight, b)]).map_err(err)
            }
            PhaseDesc::Mix(MixDesc { components }) => {
                if components.is_empty() {
                    return Err(KeyError::new(
                        format!("{key}.components"),
                        "",
                        "a mixture needs at least one component",
                    ));
                }
                if components.len() > limits::MAX_PHASE_COMPONENTS {
                    return Err(KeyError::new(
                        format!("{key}.components"),
                        "",
                        format!(
                            "has {} components; at most {} are allowed (every evaluation \
                             sums all of them)",
                            components.len(),
                            limits::MAX_PHASE_COMPONENTS
                        ),
                    ));
                }
                let mut lobes = Vec::with_capacity(components.len());
                for (i, c) in components.iter().enumerate() {
                    let ckey = format!("{key}.components[{i}]");
                    if matches!(c.phase, PhaseDesc::Mix(_) | PhaseDesc::DoubleHg(_)) {
                        let t = if matches!(c.phase, PhaseDesc::Mix(_)) {
                            "mix"
                        } else {
                            "double-hg"
                        };
                        return Err(KeyError::new(
                            format!("{ckey}.type"),
                            t,
                            "mixtures cannot be nested; list the lobes in one mixture",
                        ));
                    }
                    if !(c.weight.is_finite() && c.weight >= 0.0) {
                        return Err(KeyError::new(
                            format!("{ckey}.weight"),
                            c.weight,
                            "must be >= 0",
                        ));
                    }
                    let single = c.phase.build(&ckey)?;
                    let lobe = Lobe::try_from(single).map_err(|e| key_error(&ckey, e))?;
                    lobes.push((c.weight, lobe));
                }
                PhaseFunction::mixture(&lobes).map_err(err)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phase::Schlick;

    #[derive(Deserialize)]
    struct Medium {
        #[serde(default)]
        phase: PhaseDesc,
    }

    fn parse(s: &str) -> Result<PhaseDesc, toml::de::Error> {
        toml::from_str::<Medium>(s).map(|m| m.phase)
    }

    fn build(s: &str) -> Result<PhaseFunction, String> {
        let d = parse(s).map_err(|e| format!("parse: {e}"))?;
        d.build("media.fog.phase").map_err(|e| e.to_string())
    }

    #[test]
    fn parses_every_model() {
        assert_eq!(build("").unwrap(), PhaseFunction::isotropic());
        assert_eq!(
            build(r#"phase = { type = "isotropic" }"#).unwrap(),
            PhaseFunction::isotropic()
        );
        assert_eq!(
            build(r#"phase = { type = "rayleigh" }"#).unwrap(),
            PhaseFunction::rayleigh()
        );
        assert_eq!(
            build(r#"phase = { type = "hg", g = 0.7 }"#).unwrap(),
            PhaseFunction::henyey_greenstein(0.7).unwrap()
        );
        assert_eq!(
            build(r#"phase = { type = "schlick", k = 0.6 }"#).unwrap(),
            PhaseFunction::schlick(0.6).unwrap()
        );
        assert_eq!(
            build(r#"phase = { type = "schlick", g = 0.7 }"#).unwrap(),
            PhaseFunction::Schlick(Schlick::from_g(0.7).unwrap())
        );
        let mix = build(
            r#"phase = { type = "mix", components = [ { weight = 0.7, type = "hg", g = 0.8 }, { weight = 0.3, type = "hg", g = -0.3 } ] }"#,
        )
        .unwrap();
        assert!((mix.mean_cosine() - (0.7 * 0.8 - 0.3 * 0.3)).abs() < 1e-6);
        let dhg =
            build(r#"phase = { type = "double-hg", g1 = 0.8, g2 = -0.3, weight = 0.7 }"#).unwrap();
        assert_eq!(dhg, mix);
        // integer weights and table syntax
        let m = build(
            "[phase]\ntype = \"mix\"\n[[phase.components]]\nweight = 1\ntype = \"rayleigh\"\n[[phase.components]]\nweight = 3\ntype = \"schlick\"\nk = -0.5\n",
        )
        .unwrap();
        assert!((m.mean_cosine() - 0.75 * Schlick::new(-0.5).unwrap().mean_cosine()).abs() < 1e-6);
    }

    /// Parameters within 3e-6 of +-1 are used as written, not as their f32
    /// rounding (hostile round 17 F01: `g = 0.9999999` became 0.99999988,
    /// whose `1 - g` is 19% larger, and Seeliger's slab read 19% high, z =
    /// +402; `0.99999999` rounds to 1 in f32 and was refused as outside (-1,
    /// 1)). The value at `mu = -0.75` (the semi-infinite slab's backward
    /// direction) against the formula in f64, to f32's few roundings.
    #[test]
    fn parameters_next_to_one_are_used_as_written() {
        use crate::phase::Cosine;
        let hg = |g: f64, mu: f64| {
            (1.0 - g) * (1.0 + g)
                / (4.0 * std::f64::consts::PI * (1.0 + g * g - 2.0 * g * mu).powf(1.5))
        };
        let schlick = |k: f64, mu: f64| {
            (1.0 - k) * (1.0 + k) / (4.0 * std::f64::consts::PI * (1.0 - k * mu).powi(2))
        };
        let e = build(r#"phase = { type = "hg", g = 0.9999999999 }"#).unwrap_err();
        assert!(e.contains("g = 0.9999999999: too close to +-1"), "{e}");
        for x in [0.9999999f64, -0.9999999, 0.99999999, -0.99999999, 0.99999] {
            for mu in [-0.75f64, 0.3, 0.999] {
                let c = Cosine::from_mu(mu as f32);
                let mu = c.mu as f64;
                let p = build(&format!("phase = {{ type = \"hg\", g = {x} }}")).unwrap();
                let want = hg(x, mu);
                let got = p.eval_cosine(&c) as f64;
                assert!(
                    (got / want - 1.0).abs() < 1e-5,
                    "hg g {x} mu {mu}: {got} vs {want}"
                );
                let p = build(&format!("phase = {{ type = \"schlick\", k = {x} }}")).unwrap();
                let want = schlick(x, mu);
                let got = p.eval_cosine(&c) as f64;
                assert!(
                    (got / want - 1.0).abs() < 1e-5,
                    "schlick k {x} mu {mu}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn rejects_out_of_range_parameters_with_key_paths() {
        assert_eq!(
            build(r#"phase = { type = "hg", g = 1.2 }"#).unwrap_err(),
            "media.fog.phase.g = 1.2: must be in (-1, 1)"
        );
        assert_eq!(
            build(r#"phase = { type = "hg", g = -1.0 }"#).unwrap_err(),
            "media.fog.phase.g = -1: must be in (-1, 1)"
        );
        assert_eq!(
            build(r#"phase = { type = "schlick", k = 1.0 }"#).unwrap_err(),
            "media.fog.phase.k = 1: must be in (-1, 1)"
        );
        assert!(build(r#"phase = { type = "schlick", g = 0.99999 }"#).is_ok());
        assert_eq!(
            build(r#"phase = { type = "schlick" }"#).unwrap_err(),
            "media.fog.phase: schlick needs exactly one of `k` or `g`"
        );
        assert_eq!(
            build(r#"phase = { type = "schlick", k = 0.1, g = 0.1 }"#).unwrap_err(),
            "media.fog.phase: schlick needs exactly one of `k` or `g`"
        );
        assert_eq!(
            build(r#"phase = { type = "mix", components = [ { weight = 0.7, type = "hg", g = 0.8 }, { weight = -1, type = "hg", g = -0.3 } ] }"#).unwrap_err(),
            "media.fog.phase.components[1].weight = -1: must be >= 0"
        );
        assert_eq!(
            build(r#"phase = { type = "mix", components = [ { weight = 1, type = "hg", g = 0.8 }, { weight = 1, type = "hg", g = 2 } ] }"#).unwrap_err(),
            "media.fog.phase.components[1].g = 2: must be in (-1, 1)"
        );
        assert_eq!(
            build(
                r#"phase = { type = "mix", components = [ { weight = 0, type = "hg", g = 0.8 } ] }"#
            )
            .unwrap_err(),
            "media.fog.phase.components: a mixture needs at least one component with a positive \
             weight (weights are f32: below about 1e-38 they count as 0)"
        );
        assert_eq!(
            build(r#"phase = { type = "mix", components = [] }"#).unwrap_err(),
            "media.fog.phase.components: a mixture needs at least one component"
        );
        assert_eq!(
            build(r#"phase = { type = "double-hg", g1 = 0.8, g2 = -0.3, weight = 1.5 }"#)
                .unwrap_err(),
            "media.fog.phase.weight = 1.5: must be in [0, 1]"
        );
    }

    #[test]
    fn rejects_nested_mixtures() {
        let e = build(
            r#"phase = { type = "mix", components = [ { weight = 1, type = "isotropic" }, { weight = 1, type = "mix", components = [ { weight = 1, type = "rayleigh" } ] } ] }"#,
        )
        .unwrap_err();
        assert_eq!(
            e,
            "media.fog.phase.components[1].type = mix: mixtures cannot be nested; list the lobes in one mixture"
        );
    }

    #[test]
    fn rejects_unknown_keys_and_types() {
        for s in [
            r#"phase = { type = "hg", g = 0.5, k = 0.1 }"#,
            r#"phase = { type = "hg", gg = 0.5 }"#,
            r#"phase = { type = "rayleigh", g = 0.5 }"#,
            r#"phase = { type = "isotropic", colour = 1 }"#,
            r#"phase = { type = "mix", components = [ { weight = 1, type = "hg", g = 0.5, extra = 1 } ] }"#,
            r#"phase = { type = "mix", components = [ { type = "hg", g = 0.5 } ] }"#,
            r#"phase = { type = "hg" }"#,
            r#"phase = { type = "mie", g = 0.5 }"#,
            r#"phase = { g = 0.5 }"#,
        ] {
            assert!(parse(s).is_err(), "accepted: {s}");
        }
    }
}
