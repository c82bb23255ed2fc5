//! Key paths inside a TOML document (`media.fog.phase.components[1].g`):
//! parsing, printing, and finding the line and the text a path points to.

use std::fmt::Write as _;
use toml::de::{DeTable, DeValue};

/// One step of a key path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Segment {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// A key path from the document root.
pub type KeyPath = Vec<Segment>;

/// Whether a key can be written bare (`sigma_s`) rather than quoted (`"my fog"`).
fn is_bare(key: &str) -> bool {
    !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// The path as written in messages: `meshes[0].transform.scale`; keys that
/// are not bare TOML keys are quoted (`media."my fog".sigma_s`).
pub fn display(path: &[Segment]) -> String {
    let mut out = String::new();
    for s in path {
        match s {
            Segment::Key(k) => {
                if !out.is_empty() {
                    out.push('.');
                }
                if is_bare(k) {
                    out.push_str(k);
                } else {
                    let _ = write!(out, "{k:?}");
                }
            }
            Segment::Index(i) => {
                let _ = write!(out, "[{i}]");
            }
        }
    }
    out
}

/// Parses a path written by [`display`]. Anything it cannot read ends the
/// path (a flag name such as `--spp` gives an empty path).
pub fn parse(text: &str) -> KeyPath {
    let mut path = Vec::new();
    let mut rest = text;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix('[') {
            let Some((n, r)) = r.split_once(']') else {
                break;
            };
            let Ok(i) = n.parse() else {
                break;
            };
            path.push(Segment::Index(i));
            rest = r;
        } else if let Some(r) = rest.strip_prefix('"') {
            // A quoted key: up to the next unescaped quote.
            let mut key = String::new();
            let mut chars = r.char_indices();
            let mut end = None;
            while let Some((i, c)) = chars.next() {
                match c {
                    '\\' => {
                        if let Some((_, e)) = chars.next() {
                            key.push(e);
                        }
                    }
                    '"' => {
                        end = Some(i + 1);
                        break;
                    }
                    c => key.push(c),
                }
            }
            let Some(end) = end else {
                break;
            };
            path.push(Segment::Key(key));
            rest = &r[end..];
        } else {
            let end = rest.find(['.', '[']).unwrap_or(rest.len());
            let key = &rest[..end];
            if !is_bare(key) {
                break;
            }
            path.push(Segment::Key(key.to_string()));
            rest = &rest[end..];
        }
        rest = rest.strip_prefix('.').unwrap_or(rest);
    }
    path
}

/// Where a key path points in the source text.
#[derive(Clone, Debug, PartialEq)]
pub struct Location {
    /// 1-based line of the deepest part of the path found in the document.
    pub line: usize,
    /// The value as written, when the whole path was found and the value
    /// is short and on one line (a whole table is not repeated).
    pub value: Option<String>,
}

/// 1-based line of byte offset `at` in `text`.
pub fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

/// Finds `path` in the parsed document `root` of `text`. `None` if not even
/// the first key is in the file (a default, or a command-line flag).
pub fn locate(text: &str, root: &DeTable<'_>, path: &[Segment]) -> Option<Location> {
    let mut span: Option<std::ops::Range<usize>> = None;
    let mut value: Option<&DeValue<'_>> = None;
    let mut complete = true;
    for (depth, seg) in path.iter().enumerate() {
        let next = match (depth, seg, value) {
            (0, Segment::Key(k), _) => root.get(k.as_str()),
            (_, Segment::Key(k), Some(v)) => v.get(k.as_str()),
            (_, Segment::Index(i), Some(v)) => v.get(*i),
            _ => None,
        };
        match next {
            Some(v) => {
                span = Some(v.span());
                value = Some(v.get_ref());
            }
            None => {
                complete = false;
                break;
            }
        }
    }
    let span = span?;
    let written = text.get(span.clone()).unwrap_or("").trim();
    let shown = complete
        && !matches!(value, Some(DeValue::Table(_)))
        && !written.contains('\n')
        && !written.is_empty()
        && written.chars().count() <= 80;
    Some(Location {
        line: line_of(text, span.start),
        value: shown.then(|| written.to_string()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_round_trip() {
        for p in [
            "render.width",
            "meshes[0].transform.scale",
            "media.fog.phase.components[1].g",
            "media.\"my fog\".sigma_s",
            "lights[2]",
        ] {
            assert_eq!(display(&parse(p)), p);
        }
        // Unreadable text ends the path.
        assert_eq!(parse("a[x].b"), vec![Segment::Key("a".into())]);
        assert!(parse("camera ").is_empty());
    }

    #[test]
    fn locate_finds_lines_and_values() {
        let text = "[render]\nwidth = 8\n\n[materials.white]\ntype = \"diffuse\"\nalbedo = \"red\"\n\n[[meshes]]\nfile = \"a.obj\"\n[[meshes]]\nshape = { type = \"box\", min = [0, 0, 0], max = [1, 1, 1] }\n";
        let root = DeTable::parse(text).unwrap().into_inner();
        let at = |p: &str| locate(text, &root, &parse(p));
        assert_eq!(
            at("materials.white.albedo"),
            Some(Location {
                line: 6,
                value: Some("\"red\"".into())
            })
        );
        assert_eq!(at("render.width").unwrap().value.as_deref(), Some("8"));
        assert_eq!(at("meshes[1].shape.max").unwrap().line, 11);
        assert_eq!(
            at("meshes[1].shape.max").unwrap().value.as_deref(),
            Some("[1, 1, 1]")
        );
        // A missing key: the line of its table, no value.
        let l = at("materials.white.radiance").unwrap();
        assert_eq!((l.line, l.value), (4, None));
        assert_eq!(at("camera"), None);
    }
}
