//! Wavefront OBJ reading (through tobj) and writing.

use std::io::Write;
use std::path::Path;

use glam::Vec3;

use super::mesh::Mesh;
use crate::error::Error;

/// Loads every object of an OBJ file as one [`Mesh`] each, in file order.
///
/// Polygons are triangulated ([`triangulate`]: a convex one as a fan from
/// its first corner, a concave one by ear clipping), each corner gets one index
/// (`single_index`), points and lines are ignored and materials are not read.
/// Shading normals are kept only when every vertex of an object has one; they
/// are renormalised. Objects without faces are skipped.
///
/// Errors name the file and the problem: unreadable or missing file, a parse
/// error (as reported by tobj), text that is not UTF-8, a face of fewer than
/// three corners, a normal used by a face that is not finite or has zero
/// length, non-finite coordinates, or no triangles at all; with the line
/// where there is one.
pub fn load_obj(path: &Path) -> Result<Vec<Mesh>, String> {
    let bytes = std::fs::read(path)
        .map_err(|e| format!("{}: cannot read OBJ file: {e}", path.display()))?;
    parse_obj(&bytes, path)
}

/// tobj's options: one index per corner, points and lines ignored, and
/// polygons left to [`triangulate`] (or, in a test, to tobj's own fan).
fn tobj_options(triangulate: bool) -> tobj::LoadOptions {
    // `..Default::default()` keeps this compiling if tobj features add fields.
    #[allow(clippy::needless_update)]
    tobj::LoadOptions {
        single_index: true,
        triangulate,
        // Kept when not triangulating, so that a face of fewer than three
        // corners shows in `face_arities` (tobj reads `f 1 2` as a line).
        ignore_points: triangulate,
        ignore_lines: triangulate,
        ..Default::default()
    }
}

/// [`load_obj`] on the bytes of an OBJ file; `path` names it in errors.
pub fn parse_obj(bytes: &[u8], path: &Path) -> Result<Vec<Mesh>, String> {
    let (models, _materials) = tobj::load_obj_buf(&mut &bytes[..], &tobj_options(false), |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(
        |e| match first_non_utf8_line(bytes).or_else(|| first_bad_line(bytes)) {
            Some((line, problem)) => format!(
                "{}:{line}: invalid OBJ file: {e}: {problem}",
                path.display()
            ),
            None => format!("{}: invalid OBJ file: {e}", path.display()),
        },
    )?;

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
        let normals = if m.normals.len() == m.positions.len() {
            let mut unit = Vec::with_capacity(m.normals.len() / 3);
            for n in m.normals.chunks_exact(3) {
                let Some(u) = Vec3::new(n[0], n[1], n[2]).try_normalize() else {
                    // A normal a face uses is not finite or has no direction
                    // (hostile round 14c F9): find its line for the message
                    // (the slow scan, on this error only).
                    return Err(match first_unusable_line(bytes) {
                        Some((line, problem)) => {
                            format!("{}:{line}: invalid OBJ file: {problem}", path.display())
                        }
                        None => format!(
                            "{}: invalid OBJ file: a normal used by a face, {n:?}, is not \
                             finite or has zero length",
                            path.display()
                        ),
                    });
                };
                unit.push(u);
            }
            Some(unit)
        } else {
            None
        };
        let indices = if m.face_arities.is_empty() {
            m.indices
                .chunks_exact(3)
                .map(|t| [t[0], t[1], t[2]])
                .collect()
        } else {
            let mut tris = Vec::with_capacity(m.indices.len());
            let mut at = 0usize;
            for &n in &m.face_arities {
                let face = &m.indices[at..at + n as usize];
                at += n as usize;
                if face.len() >= 3 {
                    triangulate(face, &positions, &mut tris);
                } else if let Some((line, problem)) =
                    first_unusable_line(bytes).filter(|(_, p)| p.starts_with("a face"))
                {
                    // tobj reads `f 1 2` as a line element, like `l 1 2`
                    // (hostile round 14c F9: it was dropped without a
                    // word); the slow scan, on such files only, tells them
                    // apart. Line and point elements are ignored.
                    return Err(format!(
                        "{}:{line}: invalid OBJ file: {problem}",
                        path.display()
                    ));
                }
            }
            tris
        };
        if indices.is_empty() {
            // Only point and line elements.
            continue;
        }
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

/// Appends the triangles of polygon `face` (indices into `positions`) to
/// `out`. A convex polygon (in the plane of its Newell normal, collinear
/// corners allowed) is a fan from its first corner, as tobj triangulates
/// every polygon; a concave one is cut by ear clipping (an ear: a convex
/// corner whose triangle holds no other corner), since a fan covers area
/// outside a concave face (hostile round 10: an L-shaped face filled part of
/// its own notch). A polygon with no ear left (self-intersecting) has the
/// rest fanned.
pub fn triangulate(face: &[u32], positions: &[Vec3], out: &mut Vec<[u32; 3]>) {
    let n = face.len();
    let fan = |corners: &[usize], out: &mut Vec<[u32; 3]>| {
        for k in 1..corners.len() - 1 {
            out.push([face[corners[0]], face[corners[k]], face[corners[k + 1]]]);
        }
    };
    let all: Vec<usize> = (0..n).collect();
    if n == 3 {
        fan(&all, out);
        return;
    }
    let p = |i: usize| positions[face[i] as usize].as_dvec3();
    // Newell's normal: each component is twice the signed area of the
    // polygon projected along that axis, with the 2D coordinates (y, z),
    // (z, x), (x, y).
    let mut normal = glam::DVec3::ZERO;
    for i in 0..n {
        let (a, b) = (p(i), p((i + 1) % n));
        normal += glam::DVec3::new(
            (a.y - b.y) * (a.z + b.z),
            (a.z - b.z) * (a.x + b.x),
            (a.x - b.x) * (a.y + b.y),
        );
    }
    let m = normal.abs();
    let axis = if m.x >= m.y && m.x >= m.z {
        0
    } else if m.y >= m.z {
        1
    } else {
        2
    };
    let sign = normal[axis].signum();
    let flat: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let v = p(i);
            match axis {
                0 => (v.y, v.z),
                1 => (v.z, v.x),
                _ => (v.x, v.y),
            }
        })
        .collect();
    let turn = |a: usize, b: usize, c: usize| {
        let (o, x, y) = (flat[a], flat[b], flat[c]);
        sign * ((x.0 - o.0) * (y.1 - o.1) - (x.1 - o.1) * (y.0 - o.0))
    };
    if normal[axis] == 0.0 || (0..n).all(|i| turn(i, (i + 1) % n, (i + 2) % n) >= 0.0) {
        fan(&all, out);
        return;
    }
    let inside = |q: usize, a: usize, b: usize, c: usize| {
        turn(a, b, q) >= 0.0 && turn(b, c, q) >= 0.0 && turn(c, a, q) >= 0.0
    };
    let mut left = all;
    while left.len() > 3 {
        let k = left.len();
        let ear = (0..k).find(|&j| {
            let (a, b, c) = (left[(j + k - 1) % k], left[j], left[(j + 1) % k]);
            turn(a, b, c) > 0.0
                && !left.iter().any(|&q| {
                    q != a && q != b && q != c && flat[q] != flat[b] && inside(q, a, b, c)
                })
        });
        let Some(j) = ear else {
            fan(&left, out);
            return;
        };
        let (a, b, c) = (left[(j + k - 1) % k], left[j], left[(j + 1) % k]);
        out.push([face[a], face[b], face[c]]);
        left.remove(j);
    }
    fan(&left, out);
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

/// The first line (1-based) that is not UTF-8 text, which tobj reports as
/// a bare `read error`; with what is wrong with it.
fn first_non_utf8_line(bytes: &[u8]) -> Option<(usize, String)> {
    let e = std::str::from_utf8(bytes).err()?;
    let at = e.valid_up_to();
    let line = 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count();
    Some((
        line,
        format!("not UTF-8 text (byte {at} of the file; an OBJ file is text, is this one binary?)"),
    ))
}

/// The `f` and `vn` records of an OBJ file, as tobj reads them: `(first
/// line, 1-based; kind; the text up to any `#`)`, lines continued with a
/// trailing backslash joined (borrowed unless joined), other records left
/// out.
fn records(text: &str) -> impl Iterator<Item = (usize, &'static str, std::borrow::Cow<'_, str>)> {
    use std::borrow::Cow;
    let mut joined = String::new();
    let mut start = 0usize;
    text.lines().enumerate().filter_map(move |(i, raw)| {
        if joined.is_empty() {
            start = i + 1;
            // Fast path: most lines are vertices.
            let t = raw.trim_start();
            if !(t.starts_with('f') || t.starts_with("vn") || raw.ends_with('\\')) {
                return None;
            }
        }
        if let Some(head) = raw.strip_suffix('\\') {
            joined.push_str(head);
            joined.push(' ');
            return None;
        }
        let line: Cow<str> = if joined.is_empty() {
            Cow::Borrowed(raw)
        } else {
            joined.push_str(raw);
            Cow::Owned(std::mem::take(&mut joined))
        };
        let record = match line {
            Cow::Borrowed(l) => Cow::Borrowed(l.split('#').next().unwrap_or("")),
            Cow::Owned(l) => Cow::Owned(l.split('#').next().unwrap_or("").to_string()),
        };
        let kind = match record.split_whitespace().next()? {
            "f" => "f",
            "vn" => "vn",
            _ => return None,
        };
        Some((start, kind, record))
    })
}

/// The first line of an OBJ file that tobj reads without complaint but
/// drops or keeps in an unusable form: a face of fewer than three corners
/// (tobj drops it), or a face whose corner names a normal that is not
/// finite or has zero length (normals are renormalised for shading, which
/// neither can be). Run after tobj has accepted the file, so every index
/// is in range; `None` if there is no such line.
fn first_unusable_line(bytes: &[u8]) -> Option<(usize, String)> {
    let text = String::from_utf8_lossy(bytes);
    // Every normal, in file order: (line, value).
    let normals: Vec<(usize, [f32; 3])> = records(&text)
        .filter(|r| r.1 == "vn")
        .map(|(line, _, record)| {
            let mut n = [0.0f32; 3];
            for (slot, w) in n.iter_mut().zip(record.split_whitespace().skip(1)) {
                *slot = w.parse().unwrap_or(f32::NAN);
            }
            (line, n)
        })
        .collect();
    let mut seen_normals = 0usize;
    for (line, kind, record) in records(&text) {
        let line = &line;
        if kind == "vn" {
            seen_normals += 1;
            continue;
        }
        let corners = record.split_whitespace().skip(1);
        let count = corners.clone().take(3).count();
        if count < 3 {
            return Some((
                *line,
                format!(
                    "a face needs at least 3 corners, has {count}: `{}`",
                    record.trim()
                ),
            ));
        }
        if normals.is_empty() {
            continue;
        }
        for corner in corners {
            let Some(part) = corner.split('/').nth(2).filter(|p| !p.is_empty()) else {
                continue;
            };
            let Ok(index) = part.parse::<i64>() else {
                continue;
            };
            // A positive index counts from the file's first normal, a
            // negative one back from the last before this line.
            let k = if index > 0 {
                index - 1
            } else {
                seen_normals as i64 + index
            };
            let Some(&(at, n)) = usize::try_from(k).ok().and_then(|k| normals.get(k)) else {
                continue;
            };
            let shown = format!("vn {} {} {}", n[0], n[1], n[2]);
            if !n.iter().all(|c| c.is_finite()) {
                return Some((
                    at,
                    format!("normal `{shown}` is not finite (used by the face on line {line})"),
                ));
            }
            if glam::Vec3::from(n).try_normalize().is_none() {
                return Some((
                    at,
                    format!(
                        "normal `{shown}` has zero length, or cannot be normalised in f32 \
                         (used by the face on line {line}); normals are renormalised for \
                         shading, so each needs a direction: give a nonzero normal, or leave \
                         out the normals"
                    ),
                ));
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn area(t: [u32; 3], p: &[Vec3]) -> f32 {
        let [a, b, c] = t.map(|i| p[i as usize]);
        0.5 * (b - a).cross(c - a).length()
    }

    #[test]
    fn a_convex_polygon_is_a_fan_from_its_first_corner() {
        let p: Vec<Vec3> = (0..5)
            .map(|i| {
                let a = i as f32 * std::f32::consts::TAU / 5.0;
                Vec3::new(a.cos(), 0.0, -a.sin())
            })
            .collect();
        let mut out = Vec::new();
        triangulate(&[0, 1, 2, 3, 4], &p, &mut out);
        assert_eq!(out, vec![[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
    }

    /// Hostile round 10's L-shaped face (a 1 x 1 notch cut from a 2 x 2
    /// square): the fan from its first corner covered part of the notch.
    /// Ear clipping covers the face exactly (area 3, every triangle wound as
    /// the face, none over the notch); so it does with the corners in the
    /// other order and starting elsewhere.
    #[test]
    fn a_concave_polygon_covers_itself_and_nothing_else() {
        let xz = [
            (-1.0, -1.0),
            (-1.0, 1.0),
            (1.0, 1.0),
            (1.0, 0.0),
            (0.0, 0.0),
            (0.0, -1.0),
        ];
        let p: Vec<Vec3> = xz.iter().map(|&(x, z)| Vec3::new(x, 0.0, z)).collect();
        for start in 0..6usize {
            for reversed in [false, true] {
                let mut face: Vec<u32> = (0..6).map(|i| ((i + start) % 6) as u32).collect();
                if reversed {
                    face.reverse();
                }
                let mut out = Vec::new();
                triangulate(&face, &p, &mut out);
                assert_eq!(out.len(), 4, "{face:?}");
                let total: f32 = out.iter().map(|&t| area(t, &p)).sum();
                assert!((total - 3.0).abs() < 1e-5, "{face:?}: area {total}");
                // The face's winding: twice its signed area seen along y.
                let wound: f32 = (0..6)
                    .map(|i| {
                        let (a, b) = (p[face[i] as usize], p[face[(i + 1) % 6] as usize]);
                        (a.z - b.z) * (a.x + b.x)
                    })
                    .sum();
                for &t in &out {
                    let [a, b, c] = t.map(|i| p[i as usize]);
                    assert!(
                        (b - a).cross(c - a).y * wound > 0.0,
                        "{face:?}: {t:?} flipped"
                    );
                    let m = (a + b + c) / 3.0;
                    assert!(!(m.x > 0.0 && m.z < 0.0), "{face:?}: {t:?} over the notch");
                }
            }
        }
    }

    /// Convex quads and polygons load as before (tobj's own fan), bit for
    /// bit; the concave face does not.
    #[test]
    fn convex_faces_load_as_tobj_triangulates_them() {
        let text = b"v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nv 2 0 0\nv 3 0 0\nv 3.5 1 0\nv 2.5 2 0\nv 1.5 1 0\n\
                     f 1 2 3 4\nf 5 6 7 8 9\nf 1 3 2\n";
        let ours = parse_obj(text, Path::new("t.obj")).unwrap();
        let (models, _) = tobj::load_obj_buf(&mut &text[..], &tobj_options(true), |_| {
            Err(tobj::LoadError::OpenFileFailed)
        })
        .unwrap();
        let theirs: Vec<[u32; 3]> = models[0]
            .mesh
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        assert_eq!(ours[0].indices, theirs);
        assert_eq!(ours[0].positions.len() * 3, models[0].mesh.positions.len());
    }
}
