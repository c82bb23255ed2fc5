//! Wavefront OBJ reading (through tobj) and writing.

use std::io::Write;
use std::path::Path;

use glam::Vec3;

use super::mesh::Mesh;
use crate::error::Error;

/// Loads every object of an OBJ file as one [`Mesh`] each, in file order.
///
/// Polygons are triangulated (fan), each corner gets one index
/// (`single_index`), points and lines are ignored and materials are not read.
/// Shading normals are kept only when every vertex of an object has one; they
/// are renormalised. Objects without faces are skipped.
///
/// Errors name the file and the problem: unreadable or missing file, a parse
/// error (as reported by tobj), non-finite coordinates, or no triangles at all.
pub fn load_obj(path: &Path) -> Result<Vec<Mesh>, String> {
    let bytes = std::fs::read(path)
        .map_err(|e| format!("{}: cannot read OBJ file: {e}", path.display()))?;
    parse_obj(&bytes, path)
}

/// [`load_obj`] on the bytes of an OBJ file; `path` names it in errors.
pub fn parse_obj(bytes: &[u8], path: &Path) -> Result<Vec<Mesh>, String> {
    // `..Default::default()` keeps this compiling if tobj features add fields.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let (models, _materials) = tobj::load_obj_buf(&mut &bytes[..], &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| match first_bad_line(bytes) {
        Some((line, problem)) => format!(
            "{}:{line}: invalid OBJ file: {e}: {problem}",
            path.display()
        ),
        None => format!("{}: invalid OBJ file: {e}", path.display()),
    })?;
    let mut meshes = Vec::new();
    for (k, model) in models.into_iter().enumerate() {
        let m = &model.mesh;
        if m.indices.len() < 3 {
            continue;
        }
        let positions: Vec<Vec3> = m
            .positions
            .chunks_exact(3)
            .map(|p| Vec3::new(p[0], p[1], p[2]))
            .collect();
        let normals = (m.normals.len() == m.positions.len()).then(|| {
            m.normals
                .chunks_exact(3)
                .map(|n| {
                    Vec3::new(n[0], n[1], n[2])
                        .try_normalize()
                        .unwrap_or(Vec3::ZERO)
                })
                .collect()
        });
        let indices = m
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        let name = if model.name.is_empty() || model.name == "unnamed_object" {
            format!("object{k}")
        } else {
            model.name.clone()
        };
        let mesh = Mesh {
            positions,
            normals,
            indices,
            name,
        };
        mesh.validate()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        meshes.push(mesh);
    }
    if meshes.is_empty() {
        return Err(format!(
            "{}: OBJ file contains no triangles",
            path.display()
        ));
    }
    Ok(meshes)
}

/// The first line of an OBJ file that tobj refuses, for its error message
/// (tobj reports what is wrong, not where): `(line number, 1-based; what is
/// wrong with it)`. Checks the records a mesh needs: `v` and `vn` lines with
/// three numbers, `vt` with one to three, `f` lines with at least three
/// corners `v`, `v/vt`, `v//vn` or `v/vt/vn` whose indices are nonzero
/// integers within range: a positive index at most the number of such
/// records in the whole file (tobj resolves them when an object ends, so a
/// face may name a vertex defined after it), a negative one counting back
/// from the last record before the line (tobj resolves those at once). Lines
/// continued with a trailing backslash are joined first, as tobj joins them.
/// `None` if every line passes: the error is reported without a line then
/// (no line is ever named that is not wrong).
fn first_bad_line(bytes: &[u8]) -> Option<(usize, String)> {
    let text = String::from_utf8_lossy(bytes);
    let total = |kind: &str| {
        text.lines()
            .filter(|l| l.split_whitespace().next() == Some(kind))
            .count() as i64
    };
    let totals = [total("v"), total("vt"), total("vn")];
    let (mut nv, mut nvt, mut nvn) = (0i64, 0i64, 0i64);
    let mut joined = String::new();
    let mut start = 0usize;
    for (i, raw) in text.lines().enumerate() {
        if joined.is_empty() {
            start = i + 1;
        }
        if let Some(head) = raw.strip_suffix('\\') {
            joined.push_str(head);
            joined.push(' ');
            continue;
        }
        joined.push_str(raw);
        let line = std::mem::take(&mut joined);
        let record = line.split('#').next().unwrap_or("");
        let mut words = record.split_whitespace();
        let Some(kind) = words.next() else {
            continue;
        };
        let words: Vec<&str> = words.collect();
        let numbers = |min: usize, max: usize| -> Result<(), String> {
            if words.len() < min {
                return Err(format!("`{kind}` needs {min} numbers, has {}", words.len()));
            }
            match words.iter().take(max).find(|w| w.parse::<f32>().is_err()) {
                Some(w) => Err(format!("`{w}` is not a number")),
                None => Ok(()),
            }
        };
        let checked = match kind {
            "v" => numbers(3, 3).map(|()| nv += 1),
            "vt" => numbers(1, 3).map(|()| nvt += 1),
            "vn" => numbers(3, 3).map(|()| nvn += 1),
            "f" if words.len() < 3 => Err(format!("a face needs 3 corners, has {}", words.len())),
            "f" => words.iter().try_for_each(|corner| {
                let kinds = [
                    ("vertex", nv, totals[0]),
                    ("texture coordinate", nvt, totals[1]),
                    ("normal", nvn, totals[2]),
                ];
                let parts: Vec<&str> = corner.split('/').collect();
                if parts.len() > 3 || parts[0].is_empty() {
                    return Err(format!("`{corner}` is not a face corner"));
                }
                parts
                    .iter()
                    .zip(kinds)
                    .try_for_each(|(part, (what, before, in_file))| {
                        if part.is_empty() {
                            return Ok(());
                        }
                        let index: i64 = part.parse().map_err(|_| {
                            if part == corner {
                                format!("`{part}` is not an index")
                            } else {
                                format!("`{part}` in `{corner}` is not an index")
                            }
                        })?;
                        if index == 0 {
                            Err(format!("{what} index 0 in `{corner}` (indices start at 1)"))
                        } else if index > in_file {
                            Err(format!(
                                "{what} index {index} in `{corner}` is out of range \
                                 (the file defines {in_file})"
                            ))
                        } else if index < 0 && before + 1 + index < 1 {
                            Err(format!(
                                "{what} index {index} in `{corner}` is out of range \
                                 ({before} defined before this line)"
                            ))
                        } else {
                            Ok(())
                        }
                    })
            }),
            _ => Ok(()),
        };
        if let Err(problem) = checked {
            return Some((start, problem));
        }
    }
    None
}

/// Writes `mesh` as a one-object OBJ file (`o`, `v`, optional `vn`, and `f`
/// lines with 1-based indices). Coordinates are written with Rust's shortest
/// round-trip formatting, so [`load_obj`] reads back the same `f32` values.
pub fn write_obj(path: &Path, mesh: &Mesh) -> Result<(), Error> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut out = String::new();
    use std::fmt::Write as _;
    let name = if mesh.name.is_empty() {
        "mesh"
    } else {
        &mesh.name
    };
    let _ = writeln!(
        out,
        "# written by voltrace\no {}",
        name.replace(char::is_whitespace, "_")
    );
    for p in &mesh.positions {
        let _ = writeln!(out, "v {} {} {}", p.x, p.y, p.z);
    }
    if let Some(ns) = &mesh.normals {
        for n in ns {
            let _ = writeln!(out, "vn {} {} {}", n.x, n.y, n.z);
        }
    }
    for t in &mesh.indices {
        let [a, b, c] = t.map(|i| i + 1);
        if mesh.normals.is_some() {
            let _ = writeln!(out, "f {a}//{a} {b}//{b} {c}//{c}");
        } else {
            let _ = writeln!(out, "f {a} {b} {c}");
        }
    }
    let mut f = std::fs::File::create(path).map_err(io)?;
    f.write_all(out.as_bytes()).map_err(io)?;
    Ok(())
}
