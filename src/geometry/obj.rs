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
    .map_err(|e| format!("{}: invalid OBJ file: {e}", path.display()))?;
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
