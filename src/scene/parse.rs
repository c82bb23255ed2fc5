//! Reading a TOML description (scene or study file) into its serde type, with
//! errors a user can act on: each names the file, the key path, the value as
//! written and what is accepted, and the line:
//!
//! ```text
//! scenes/x.toml: materials.white.albedo = "red": expected a number or an [r, g, b] array of three numbers (line 10)
//! scenes/x.toml: render.spq = 3: unknown key; expected one of: width, height, spp, ... (line 5)
//! scenes/x.toml: materials.white.albedo: duplicate key (each key may be given once) (line 11)
//! ```
//!
//! Errors found later, while building (a [`KeyError`] naming a key path),
//! get the same line and form through [`locate_key_error`].

use super::de::{segments, split_nested};
use super::key_path::{self, KeyPath, Segment};
use crate::error::{Error, KeyError, Result};
use std::path::Path;
use toml::de::DeTable;

/// Parses any TOML document into `T`, reporting the key path, the value and
/// the line of a failure (used for scene and study files alike).
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, file: &Path) -> Result<T> {
    let fail = |message: String| Error::File {
        file: file.to_path_buf(),
        message,
    };
    let root = DeTable::parse(text).map_err(|e| fail(syntax_message(text, &e)))?;
    let de = toml::Deserializer::parse(text).map_err(|e| fail(syntax_message(text, &e)))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let mut path = segments(e.path());
        let inner = e.into_inner();
        let (below, msg) = split_nested(inner.message());
        path.extend(below);
        let problem = explain(&mut path, msg);
        fail(located(text, root.get_ref(), &path, None, &problem))
    })
}

/// `key = value: problem (line N)`, with the value as written in the file
/// when the path points to a short value, else the value given (if any).
fn located(
    text: &str,
    root: &DeTable<'_>,
    path: &[Segment],
    given: Option<&str>,
    problem: &str,
) -> String {
    let loc = key_path::locate(text, root, path);
    let key = key_path::display(path);
    let value = loc
        .as_ref()
        .and_then(|l| l.value.clone())
        .or_else(|| given.filter(|v| !v.is_empty()).map(str::to_string));
    let mut out = match (key.is_empty(), value) {
        (true, _) => problem.to_string(),
        (false, Some(v)) => format!("{key} = {v}: {problem}"),
        (false, None) => format!("{key}: {problem}"),
    };
    if let Some(l) = loc {
        out.push_str(&format!(" (line {})", l.line));
    }
    out
}

/// A build error of the file `text` as a [`Error::File`], with the line of
/// its key appended when the key is in the file (see [`with_line`]).
pub fn locate_key_error(text: &str, file: &Path, e: KeyError) -> Error {
    Error::File {
        file: file.to_path_buf(),
        message: with_line(text, &e),
    }
}

/// `key = value: problem (line N)`: a [`KeyError`] with the line of its key
/// when the key is in the file `text`, and the value as written there when
/// the key holds a short value (`1e-9`, not the check's `0.000000001`);
/// otherwise the value the check reports.
pub fn with_line(text: &str, e: &KeyError) -> String {
    let path = key_path::parse(&e.key);
    // A key the parser cannot read (a flag) keeps its text and no line.
    if path.is_empty() || key_path::display(&path) != e.key {
        return e.to_string();
    }
    match DeTable::parse(text) {
        Ok(root) => located(text, root.get_ref(), &path, Some(&e.value), &e.problem),
        Err(_) => e.to_string(),
    }
}

/// A TOML syntax error on one line, naming a duplicate key by its path.
fn syntax_message(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().replace('\n', "; ");
    let Some(span) = e.span() else {
        return format!("invalid TOML: {msg}");
    };
    let line = key_path::line_of(text, span.start);
    if msg == "duplicate key"
        && let Some(path) = duplicate_key_path(text, span.clone())
    {
        return format!("{path}: duplicate key (each key may be given once) (line {line})");
    }
    format!("invalid TOML: {msg} (line {line})")
}

/// The dotted path of the key at `span` (the report of a duplicate key):
/// the enclosing `[table]` header, the key of the line, and the inline-table
/// key, as far as they can be read off the text.
fn duplicate_key_path(text: &str, span: std::ops::Range<usize>) -> Option<String> {
    let key = text.get(span.clone())?.trim();
    let line_start = text[..span.start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[span.start..]
        .find('\n')
        .map_or(text.len(), |i| span.start + i);
    let line = &text[line_start..line_end];
    // `[a.b]` gives `a.b`; `[[a]]` gives `a[i]`, i counting the `[[a]]`
    // headers up to this one.
    let header = |l: &str| -> Option<(String, bool)> {
        let t = l.trim();
        let array = t.starts_with("[[");
        t.starts_with('[').then(|| {
            let name: String = t
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .split_whitespace()
                .collect();
            (name, array)
        })
    };
    let indexed = |name: &str, upto: usize| {
        let n = text[..upto]
            .lines()
            .filter(|l| header(l) == Some((name.to_string(), true)))
            .count();
        format!("{name}[{}]", n.saturating_sub(1))
    };
    if let Some((h, _)) = header(line) {
        return Some(format!("[{h}]"));
    }
    let mut parts: Vec<String> = Vec::new();
    let before = &text[..line_start];
    if let Some((h, array)) = before.lines().rev().find_map(header)
        && !h.is_empty()
    {
        parts.push(if array { indexed(&h, line_start) } else { h });
    }
    let eq = line.find('=')?;
    let line_key: String = line[..eq].split_whitespace().collect();
    let offset = span.start - line_start;
    parts.push(line_key);
    if offset > eq {
        parts.push(key.to_string());
    }
    Some(parts.join("."))
}

/// Rewrites a serde message into what is wrong and what is accepted; keys
/// named by the message (`unknown field`, `missing field`) are moved into
/// `path`. Rust type names (`f64`, `u32`) become words.
fn explain(path: &mut KeyPath, msg: &str) -> String {
    let ticked = |s: &str| -> Option<String> {
        let a = s.find('`')?;
        let b = s[a + 1..].find('`')?;
        Some(s[a + 1..a + 1 + b].to_string())
    };
    // Some deserializers already put the key named by the message in the path.
    let push_key = |path: &mut KeyPath, k: String| {
        let k = Segment::Key(k);
        if path.last() != Some(&k) {
            path.push(k);
        }
    };
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        if let Some(k) = ticked(rest) {
            push_key(path, k);
        }
        let accepted = rest
            .split_once(", ")
            .map(|(_, a)| a.replace('`', ""))
            .unwrap_or_default();
        return if accepted == "there are no fields" {
            "unknown key; this table takes no other keys".into()
        } else {
            format!("unknown key; {accepted}").replace("expected one of ", "expected one of: ")
        };
    }
    if let Some(rest) = msg.strip_prefix("missing field ") {
        if let Some(k) = ticked(rest) {
            push_key(path, k);
        }
        return "missing: this key is required".into();
    }
    if let Some(rest) = msg.strip_prefix("duplicate field ") {
        if let Some(k) = ticked(rest) {
            push_key(path, k);
        }
        return "duplicate key (each key may be given once)".into();
    }
    if let Some(rest) = msg.strip_prefix("unknown variant ") {
        let accepted = rest
            .split_once(", ")
            .map(|(_, a)| a.replace('`', "\""))
            .unwrap_or_default();
        return format!("unknown value; {accepted}");
    }
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = msg.strip_prefix(prefix)
            && let Some((_, expected)) = rest.rsplit_once(", expected ")
        {
            return format!("expected {}", words(expected));
        }
    }
    if let Some(rest) = msg.strip_prefix("invalid length ")
        && let Some((n, expected)) = rest.split_once(", expected ")
    {
        return format!("has {n} elements; expected {}", words(expected));
    }
    if msg.starts_with("data did not match any variant") {
        return "has the wrong type".into();
    }
    msg.to_string()
}

/// Rust type names in serde's `expected ...` as words.
fn words(expected: &str) -> String {
    match expected {
        "i8" | "i16" | "i32" | "i64" | "isize" => "an integer".into(),
        "u8" => "an integer from 0 to 255".into(),
        "u16" => "an integer from 0 to 65535".into(),
        "u32" => "an integer from 0 to 4294967295".into(),
        "u64" | "usize" => "an integer >= 0".into(),
        "f32" | "f64" => "a number".into(),
        "a sequence" => "an array".into(),
        "a map" => "a table".into(),
        s if s.starts_with("struct ") || s.starts_with("map") => "a table".into(),
        s if s.starts_with("a tuple of size ") => {
            format!("an array of {} elements", &s["a tuple of size ".len()..])
        }
        s => s.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicate_keys_are_named_by_path() {
        let e = |t: &str| syntax_message(t, &DeTable::parse(t).unwrap_err());
        assert_eq!(
            e("[materials.white]\ntype = \"diffuse\"\nalbedo = 1\nalbedo = 2\n"),
            "materials.white.albedo: duplicate key (each key may be given once) (line 4)"
        );
        assert_eq!(
            e("[render]\nspp = 1\n[render]\n"),
            "[render]: duplicate key (each key may be given once) (line 3)"
        );
        assert_eq!(
            e("[[meshes]]\nshape = { type = \"box\", type = \"quad\" }\n"),
            "meshes[0].shape.type: duplicate key (each key may be given once) (line 2)"
        );
    }

    #[test]
    fn serde_messages_become_words() {
        let mut p = Vec::new();
        assert_eq!(
            explain(&mut p, "invalid type: string \"x\", expected f64"),
            "expected a number"
        );
        assert_eq!(
            explain(
                &mut p,
                "unknown field `spq`, expected one of `width`, `height`"
            ),
            "unknown key; expected one of: width, height"
        );
        assert_eq!(key_path::display(&p), "spq");
        assert_eq!(
            explain(&mut Vec::new(), "invalid value: integer `-1`, expected u32"),
            "expected an integer from 0 to 4294967295"
        );
    }
}
