//! Serde helpers for the description types, written so that every
//! deserialization error keeps its key path and says what is accepted.
//!
//! serde's derived `#[serde(tag = "type")]` and `#[serde(untagged)]` enums
//! buffer their input and lose the key path of an error inside them (a wrong
//! `albedo` was reported as `materials.white: data did not match any variant
//! of untagged enum ColorDesc`). Instead:
//!
//! - [`tagged`] reads a table, dispatches on its `type` key to one plain
//!   struct per variant, and deserializes that struct with the path tracked;
//! - [`OneOrThree`] and [`IntegerOrWord`] are hand-written visitors for the
//!   "number or `[r, g, b]`" and "count or `\"unlimited\"`" values, whose
//!   `expecting` text is the message the user sees.
//!
//! An error found below a table is passed up as a message that carries its
//! relative key path ([`nested`]); [`super::parse`] joins the pieces into the
//! full path and prints `file: key.path = value: problem (line N)`.

use super::key_path::{self, KeyPath, Segment};
use serde::de::{self, Deserialize, DeserializeOwned, Deserializer, SeqAccess, Visitor};
use std::fmt;

/// Marks the start and the end of a relative key path inside an error
/// message (an ASCII control character that no TOML message contains).
const MARK: char = '\u{1f}';

/// A serde error `message` located at `path` below the value being read.
pub fn nested<E: de::Error>(path: &[Segment], message: &str) -> E {
    E::custom(format!("{MARK}{}{MARK}{message}", key_path::display(path)))
}

/// Splits a message made by [`nested`] into its relative path and the
/// message proper; other messages have an empty path.
pub fn split_nested(message: &str) -> (KeyPath, &str) {
    if let Some(rest) = message.strip_prefix(MARK)
        && let Some((path, msg)) = rest.split_once(MARK)
    {
        return (key_path::parse(path), msg);
    }
    (Vec::new(), message)
}

/// The relative path and message of an error from deserializing a value
/// with [`serde_path_to_error`] (the two paths joined).
fn path_and_message(e: serde_path_to_error::Error<toml::de::Error>) -> (KeyPath, String) {
    let mut path = segments(e.path());
    let inner = e.into_inner();
    let (below, msg) = split_nested(inner.message());
    path.extend(below);
    (path, msg.to_string())
}

/// The segments of a [`serde_path_to_error::Path`].
pub fn segments(path: &serde_path_to_error::Path) -> KeyPath {
    use serde_path_to_error::Segment as S;
    path.iter()
        .filter_map(|s| match s {
            S::Map { key } => Some(Segment::Key(key.clone())),
            S::Seq { index } => Some(Segment::Index(*index)),
            S::Enum { .. } | S::Unknown => None,
        })
        .collect()
}

/// Deserializes the variant struct `T` from the rest of a tagged table
/// (its keys without `type`), keeping the key path of any error.
pub fn fields<T: DeserializeOwned>(rest: toml::Table) -> Result<T, (KeyPath, String)> {
    serde_path_to_error::deserialize(toml::Value::Table(rest)).map_err(path_and_message)
}

/// A variant of a tagged table: its `type` names (the first is the one
/// listed in messages; the others are aliases) and how to read its keys.
pub type Variant<T> = (
    &'static [&'static str],
    fn(toml::Table) -> Result<T, (KeyPath, String)>,
);

/// Reads a table with a `type` key and builds the variant it names. `what`
/// names the kind of thing in messages (`"material"`, `"phase function"`).
pub fn tagged<'de, D, T>(d: D, what: &str, variants: &[Variant<T>]) -> Result<T, D::Error>
where
    D: Deserializer<'de>,
{
    let names = || {
        variants
            .iter()
            .map(|v| format!("\"{}\"", v.0[0]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let value = toml::Value::deserialize(d)?;
    let toml::Value::Table(mut table) = value else {
        return Err(nested(
            &[],
            &format!(
                "expected a table with a `type` key ({what} types: {})",
                names()
            ),
        ));
    };
    let kind = match table.remove("type") {
        None => {
            return Err(nested(
                &[],
                &format!("missing key `type` ({what} types: {})", names()),
            ));
        }
        Some(toml::Value::String(s)) => s,
        Some(_) => {
            return Err(nested(
                &[Segment::Key("type".into())],
                &format!("expected a string: one of {}", names()),
            ));
        }
    };
    let Some((_, build)) = variants.iter().find(|v| v.0.contains(&kind.as_str())) else {
        return Err(nested(
            &[Segment::Key("type".into())],
            &format!("unknown {what} type; expected one of {}", names()),
        ));
    };
    build(table).map_err(|(path, msg)| nested(&path, &msg))
}

/// The keys of a variant that has none besides `type` (any other key is an
/// error).
#[derive(Clone, Copy, Debug, Default, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NoKeys {}

/// A number, or an array of exactly three numbers (a grey value or an RGB
/// colour, a uniform or per-axis scale). Integers are accepted as numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OneOrThree {
    /// A single number.
    One(f64),
    /// Three numbers.
    Three([f64; 3]),
}

impl OneOrThree {
    /// Reads a [`OneOrThree`]; `expecting` is the message for anything else,
    /// e.g. `"a number or an [r, g, b] array of three numbers"`.
    pub fn deserialize_expecting<'de, D: Deserializer<'de>>(
        d: D,
        expecting: &'static str,
    ) -> Result<Self, D::Error> {
        d.deserialize_any(OneOrThreeVisitor(expecting))
    }
}

struct OneOrThreeVisitor(&'static str);

/// Only a number (integer or float).
struct Number(f64);

impl<'de> Deserialize<'de> for Number {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Number;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Number, E> {
                Ok(Number(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Number, E> {
                Ok(Number(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Number, E> {
                Ok(Number(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Visitor<'de> for OneOrThreeVisitor {
    type Value = OneOrThree;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(self.0)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<OneOrThree, E> {
        Ok(OneOrThree::One(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<OneOrThree, E> {
        Ok(OneOrThree::One(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<OneOrThree, E> {
        Ok(OneOrThree::One(v as f64))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<OneOrThree, A::Error> {
        let mut out = [0.0; 3];
        let mut n = 0usize;
        loop {
            match seq.next_element::<Number>() {
                Ok(Some(Number(v))) => {
                    if n < 3 {
                        out[n] = v;
                    }
                    n += 1;
                }
                Ok(None) => break,
                Err(_) => {
                    return Err(de::Error::custom(format!(
                        "element {n} is not a number; expected {}",
                        self.0
                    )));
                }
            }
        }
        if n != 3 {
            return Err(de::Error::custom(format!(
                "has {n} element{}; expected {}",
                if n == 1 { "" } else { "s" },
                self.0
            )));
        }
        Ok(OneOrThree::Three(out))
    }
}

/// Reads an array of exactly `N` elements (a `[x, y, z]` position, a
/// `[width, height]` size). serde's own `[T; N]` stops after `N` elements,
/// and the TOML document reader then drops any further ones without a word
/// (`camera.up = [0, 1, 0, "x"]` was accepted); this refuses them.
pub fn exact_array<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Copy + Default,
{
    struct V<T, const N: usize>(std::marker::PhantomData<T>);
    impl<'de, T: Deserialize<'de> + Copy + Default, const N: usize> Visitor<'de> for V<T, N> {
        type Value = [T; N];
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "an array of length {N}")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
            let mut out = [T::default(); N];
            for (i, slot) in out.iter_mut().enumerate() {
                match seq.next_element::<T>()? {
                    Some(v) => *slot = v,
                    None => return Err(de::Error::invalid_length(i, &self)),
                }
            }
            let mut n = N;
            while seq.next_element::<de::IgnoredAny>()?.is_some() {
                n += 1;
            }
            if n != N {
                return Err(de::Error::invalid_length(n, &self));
            }
            Ok(out)
        }
    }
    d.deserialize_seq(V::<T, N>(std::marker::PhantomData))
}

/// [`exact_array`] for an optional key (used with `#[serde(default)]`).
pub fn exact_array_opt<'de, D, T, const N: usize>(d: D) -> Result<Option<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Copy + Default,
{
    exact_array(d).map(Some)
}

/// `v` as an `f32`, or why not: a nonzero value whose `f32` is zero or
/// subnormal (below [`f32::MIN_POSITIVE`], about 1.2e-38) is refused, since
/// it would silently become 0 or lose its precision (hostile round 14c F10:
/// `radiance = 1e-46` rendered as 0 without the zero-radiance warning). For
/// colours and coefficients, not coordinates. Non-finite values pass through
/// (infinite past f32's range) for the caller's finiteness check.
pub fn normal_f32(v: f64) -> Result<f32, String> {
    let f = v as f32;
    if v != 0.0 && f.abs() < f32::MIN_POSITIVE {
        return Err(format!(
            "{v:e} is below the smallest normal f32 (1.2e-38): use 0 for none"
        ));
    }
    Ok(f)
}

/// Deserializes an `f32` coefficient through [`normal_f32`].
pub fn coefficient<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    normal_f32(f64::deserialize(d)?).map_err(de::Error::custom)
}

/// [`coefficient`] for an optional key (used with `#[serde(default)]`).
pub fn coefficient_opt<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f32>, D::Error> {
    coefficient(d).map(Some)
}

/// An integer, or one of a few words (`max_depth = 8` or `"unlimited"`).
#[derive(Clone, Debug, PartialEq)]
pub enum IntegerOrWord {
    /// An integer.
    Integer(i64),
    /// One of the accepted words.
    Word(&'static str),
}

impl IntegerOrWord {
    /// Reads an integer or one of `words`; `expecting` is the message for
    /// anything else.
    pub fn deserialize_expecting<'de, D: Deserializer<'de>>(
        d: D,
        words: &'static [&'static str],
        expecting: &'static str,
    ) -> Result<Self, D::Error> {
        struct V(&'static [&'static str], &'static str);
        impl Visitor<'_> for V {
            type Value = IntegerOrWord;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(self.1)
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<IntegerOrWord, E> {
                Ok(IntegerOrWord::Integer(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<IntegerOrWord, E> {
                i64::try_from(v)
                    .map(IntegerOrWord::Integer)
                    .map_err(|_| E::custom(format!("too large; expected {}", self.1)))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<IntegerOrWord, E> {
                self.0
                    .iter()
                    .find(|w| **w == v)
                    .map(|w| IntegerOrWord::Word(w))
                    .ok_or_else(|| E::custom(format!("unknown word; expected {}", self.1)))
            }
        }
        d.deserialize_any(V(words, expecting))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_messages_carry_their_path() {
        let e: toml::de::Error = nested(
            &[Segment::Key("phase".into()), Segment::Index(2)],
            "bad thing",
        );
        let (p, m) = split_nested(e.message());
        assert_eq!(key_path::display(&p), "phase[2]");
        assert_eq!(m, "bad thing");
        assert_eq!(split_nested("plain").0, Vec::new());
    }

    #[test]
    fn values_below_normal_f32_are_refused() {
        assert_eq!(normal_f32(0.0), Ok(0.0));
        assert_eq!(normal_f32(-0.0), Ok(0.0));
        assert_eq!(normal_f32(2.0), Ok(2.0));
        assert_eq!(normal_f32(1.2e-38), Ok(1.2e-38));
        for v in [1e-46, 1e-39, -1e-40, 1.1e-38] {
            let e = normal_f32(v).unwrap_err();
            assert!(e.contains("below the smallest normal f32 (1.2e-38)"), "{e}");
        }
        assert_eq!(
            normal_f32(1e-46).unwrap_err(),
            "1e-46 is below the smallest normal f32 (1.2e-38): use 0 for none"
        );
        assert!(normal_f32(1e39).unwrap().is_infinite());
        assert!(normal_f32(f64::NAN).unwrap().is_nan());
    }
}
