//! Indexed triangle meshes.

use glam::Vec3;
use rayon::slice::ParallelSliceMut;

use super::transform::Transform;

/// The signed volume of a closed mesh ([`Mesh::signed_volume`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignedVolume {
    /// Signed enclosed volume, cubic scene units (negative: inside out).
    pub volume: f64,
    /// Sum of the magnitudes of the tetrahedron volumes: the scale against
    /// which `volume` is compared (rounding makes `volume` uncertain by
    /// about 1e-15 of it).
    pub magnitude: f64,
}

/// Largest magnitude of a vertex coordinate, scene units: the watertight
/// triangle test multiplies two sheared coordinates in f32, which stays
/// finite up to about 1e19 (hostile round 10: larger triangles vanished).
pub const MAX_COORDINATE: f32 = 1e18;

impl SignedVolume {
    /// Relative tolerance below which the volume counts as zero.
    const TOLERANCE: f64 = 1e-9;

    /// The normals point inward (the volume is clearly negative).
    pub fn is_inside_out(&self) -> bool {
        self.volume < -Self::TOLERANCE * self.magnitude
    }

    /// The mesh encloses no volume (e.g. two copies of a surface glued
    /// back to back).
    pub fn is_flat(&self) -> bool {
        self.volume.abs() <= Self::TOLERANCE * self.magnitude
    }
}

/// An indexed triangle mesh.
///
/// Triangles are wound counter-clockwise seen from the side their geometric
/// normal `(v1 - v0) x (v2 - v0)` points to; for a closed mesh that side is the
/// outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, scene units.
    pub positions: Vec<Vec3>,
    /// Optional per-vertex shading normals (unit length, same length as
    /// `positions`).
    pub normals: Option<Vec<Vec3>>,
    /// Triangles as indices into `positions`.
    pub indices: Vec<[u32; 3]>,
    /// Name (the OBJ object name, or the generator's name).
    pub name: String,
}

impl Mesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    /// The three vertices of triangle `i`. Panics if `i` or an index is out of
    /// range (see [`Mesh::validate`]).
    #[inline]
    pub fn triangle(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[i];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Total surface area, squared scene units.
    pub fn area(&self) -> f32 {
        let sum: f64 = (0..self.indices.len())
            .map(|i| {
                let [a, b, c] = self.triangle(i).map(|v| v.as_dvec3());
                0.5 * (b - a).cross(c - a).length()
            })
            .sum();
        sum as f32
    }

    /// Checks that every index is in range, every position is finite and
    /// within [`MAX_COORDINATE`], and the normals (if any) match the positions
    /// in number and are finite.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len();
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(format!(
                "mesh '{}': vertex {i} has a non-finite position {:?}",
                self.name, self.positions[i]
            ));
        }
        if let Some(i) = self
            .positions
            .iter()
            .position(|p| p.abs().max_element() > MAX_COORDINATE)
        {
            return Err(format!(
                "mesh '{}': vertex {i} at {:?} is beyond {MAX_COORDINATE:e} from the origin \
                 (after its transform): the f32 triangle test multiplies two coordinates, \
                 which overflows there; scale the scene down",
                self.name, self.positions[i]
            ));
        }
        if let Some(normals) = &self.normals {
            if normals.len() != n {
                return Err(format!(
                    "mesh '{}': {} normals for {} vertices",
                    self.name,
                    normals.len(),
                    n
                ));
            }
            if let Some(i) = normals.iter().position(|v| !v.is_finite()) {
                return Err(format!(
                    "mesh '{}': normal {i} is not finite: {:?}",
                    self.name, normals[i]
                ));
            }
        }
        for (t, tri) in self.indices.iter().enumerate() {
            if let Some(&bad) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(format!(
                    "mesh '{}': triangle {t} uses vertex {bad}, but there are only {n} vertices",
                    self.name
                ));
            }
        }
        Ok(())
    }

    /// The mesh placed by `transform`: positions through
    /// [`Transform::matrix`], normals through the inverse transpose of its
    /// linear part and renormalised. A mirroring transform (negative
    /// determinant) also reverses each triangle's winding, so the geometric
    /// normal keeps pointing to the same (e.g. outer) side of the surface.
    ///
    /// A singular transform (a zero scale factor) collapses the mesh; its
    /// normals are then dropped. Scene loading should reject it first with
    /// [`Transform::validate`].
    pub fn transformed(&self, transform: &Transform) -> Mesh {
        let m = transform.matrix();
        let positions = self
            .positions
            .iter()
            .map(|&p| m.transform_point3(p))
            .collect();
        let nm = transform.normal_matrix();
        let normals = match (&self.normals, nm) {
            (Some(ns), Some(nm)) => Some(
                ns.iter()
                    .map(|&n| (nm * n).try_normalize().unwrap_or(n))
                    .collect(),
            ),
            _ => None,
        };
        let mirror = glam::Mat3::from(m.matrix3).determinant() < 0.0;
        let indices = if mirror {
            self.indices.iter().map(|&[a, b, c]| [a, c, b]).collect()
        } else {
            self.indices.clone()
        };
        Mesh {
            positions,
            normals,
            indices,
            name: self.name.clone(),
        }
    }

    /// The volume enclosed by a closed mesh, signed: positive when the
    /// geometric normals point outward, negative when the mesh is inside
    /// out. It is the sum over triangles `(a, b, c)` of the signed volumes
    /// `det(a - r, b - r, c - r) / 6` of the tetrahedra they span with a
    /// reference point `r` (divergence theorem); `r` is the centre of the
    /// bounding box, so that a mesh far from the origin does not lose its
    /// volume to cancellation, and the sum is taken in `f64`.
    ///
    /// Meaningful only for closed meshes ([`Mesh::is_closed`]); cubic scene
    /// units.
    pub fn signed_volume(&self) -> SignedVolume {
        self.signed_volume_of(0..self.indices.len() as u32)
    }

    /// Welded vertex ids: positions with bitwise-equal coordinates (and
    /// `-0.0 == 0.0`) get the same id, the smallest index among them, so ids
    /// keep the order of first appearance. Welded by sorting (no hashing).
    fn weld_ids(&self) -> Vec<u32> {
        let key = |p: Vec3| {
            let z = |x: f32| if x == 0.0 { 0u32 } else { x.to_bits() };
            [z(p.x), z(p.y), z(p.z)]
        };
        let mut order: Vec<([u32; 3], u32)> = self
            .positions
            .iter()
            .enumerate()
            .map(|(i, &p)| (key(p), i as u32))
            .collect();
        order.par_sort_unstable();
        let mut ids = vec![0u32; self.positions.len()];
        for group in order.chunk_by(|a, b| a.0 == b.0) {
            // Sorted by index within a group: the first is the smallest.
            let first = group[0].1;
            for &(_, i) in group {
                ids[i as usize] = first;
            }
        }
        ids
    }

    /// The connected pieces of the mesh: triangles joined through shared
    /// (welded, [`Mesh::weld_ids`]) vertices. Each piece lists its triangle
    /// indices in increasing order; pieces are ordered by their first
    /// triangle. Indices must be valid ([`Mesh::validate`]).
    pub fn components(&self) -> Vec<Vec<u32>> {
        let ids = self.weld_ids();
        // Union-find over welded vertex ids, with path halving.
        let mut parent: Vec<u32> = (0..self.positions.len() as u32).collect();
        fn find(parent: &mut [u32], mut x: u32) -> u32 {
            while parent[x as usize] != x {
                let up = parent[parent[x as usize] as usize];
                parent[x as usize] = up;
                x = up;
            }
            x
        }
        for tri in &self.indices {
            let v = tri.map(|i| ids[i as usize]);
            for k in 1..3 {
                let (a, b) = (find(&mut parent, v[0]), find(&mut parent, v[k]));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
        let mut piece_of_root = vec![u32::MAX; self.positions.len()];
        let mut pieces: Vec<Vec<u32>> = Vec::new();
        for (t, tri) in self.indices.iter().enumerate() {
            let root = find(&mut parent, ids[tri[0] as usize]) as usize;
            if piece_of_root[root] == u32::MAX {
                piece_of_root[root] = pieces.len() as u32;
                pieces.push(Vec::new());
            }
            pieces[piece_of_root[root] as usize].push(t as u32);
        }
        pieces
    }

    /// The signed volume ([`Mesh::signed_volume`]) of the triangles `tris`
    /// alone (a closed piece, [`Mesh::components`]), about the centre of the
    /// whole mesh's bounding box.
    pub fn signed_volume_of(&self, tris: impl IntoIterator<Item = u32>) -> SignedVolume {
        let r = self.bounding_centre();
        let (mut volume, mut magnitude) = (0.0f64, 0.0f64);
        for t in tris {
            let [a, b, c] =
                self.indices[t as usize].map(|i| self.positions[i as usize].as_dvec3() - r);
            let term = a.dot(b.cross(c)) / 6.0;
            volume += term;
            magnitude += term.abs();
        }
        SignedVolume { volume, magnitude }
    }

    /// The generalised winding number of the triangles `tris` at `p`: the sum
    /// of their signed solid angles seen from `p`, over `4 pi` (Jacobson,
    /// Kavan and Sorkine-Hornung 2013, "Robust inside-outside segmentation
    /// using generalized winding numbers"; each solid angle by Van Oosterom
    /// and Strackee 1983, in f64). For a closed, outward-facing piece it is 1
    /// inside, 0 outside (-1 and 0 for an inward-facing one), and between on
    /// the surface.
    pub fn winding_number(&self, p: glam::DVec3, tris: impl IntoIterator<Item = u32>) -> f64 {
        let mut omega = 0.0f64;
        for t in tris {
            let [a, b, c] =
                self.indices[t as usize].map(|i| self.positions[i as usize].as_dvec3() - p);
            let (la, lb, lc) = (a.length(), b.length(), c.length());
            let num = a.dot(b.cross(c));
            let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
            omega += 2.0 * num.atan2(den);
        }
        omega / (4.0 * std::f64::consts::PI)
    }

    fn bounding_centre(&self) -> glam::DVec3 {
        let mut lo = glam::DVec3::splat(f64::INFINITY);
        let mut hi = glam::DVec3::splat(f64::NEG_INFINITY);
        for p in &self.positions {
            lo = lo.min(p.as_dvec3());
            hi = hi.max(p.as_dvec3());
        }
        0.5 * (lo + hi)
    }

    /// Checks that the mesh is closed and consistently oriented.
    ///
    /// Positions are first welded exactly (bitwise equal coordinates, with
    /// `-0.0 == 0.0`), so meshes whose triangles do not share indices (such as
    /// OBJ files loaded with one index per corner) are handled. Then every
    /// undirected edge must be used by exactly two triangles, once in each
    /// direction. The error counts the boundary edges (used once),
    /// non-manifold edges (used three or more times), inconsistently oriented
    /// edges (used twice in the same direction) and degenerate triangles (two
    /// corners welded together), and gives one example edge.
    pub fn is_closed(&self) -> Result<(), String> {
        if self.indices.is_empty() {
            return Err(format!("mesh '{}' has no triangles", self.name));
        }
        self.validate()?;
        let ids = self.weld_ids();
        // Every directed edge as (lo, hi, forward = lo -> hi), sorted, so the
        // uses of one undirected edge are adjacent.
        let mut edges: Vec<(u32, u32, bool)> = Vec::with_capacity(3 * self.indices.len());
        let mut degenerate = 0usize;
        for tri in &self.indices {
            let v = tri.map(|i| ids[i as usize]);
            if v[0] == v[1] || v[1] == v[2] || v[2] == v[0] {
                degenerate += 1;
                continue;
            }
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b), a < b));
            }
        }
        edges.par_sort_unstable();
        let mut boundary = 0usize;
        let mut non_manifold = 0usize;
        let mut misoriented = 0usize;
        let mut example: Option<((u32, u32), String)> = None;
        // In sorted order: a deterministic example.
        for uses in edges.chunk_by(|a, b| (a.0, a.1) == (b.0, b.1)) {
            let fwd = uses.iter().filter(|e| e.2).count();
            let what = match uses.len() {
                1 => {
                    boundary += 1;
                    "boundary (used by one triangle)"
                }
                2 if fwd == 1 => continue,
                2 => {
                    misoriented += 1;
                    "inconsistently oriented (both triangles use it in the same direction)"
                }
                _ => {
                    non_manifold += 1;
                    "non-manifold (used by more than two triangles)"
                }
            };
            if example.is_none() {
                example = Some(((uses[0].0, uses[0].1), what.to_string()));
            }
        }
        if boundary + non_manifold + misoriented + degenerate == 0 {
            return Ok(());
        }
        // A weld id is the index of the first position with that key.
        let first = |welded: u32| self.positions[welded as usize];
        let example = match example {
            Some(((a, b), what)) => format!(
                "; e.g. the edge {:?} - {:?} is {what}",
                first(a).to_array(),
                first(b).to_array()
            ),
            None => String::new(),
        };
        Err(format!(
            "mesh '{}' is not closed: {boundary} boundary edges, {non_manifold} non-manifold edges, \
             {misoriented} inconsistently oriented edges, {degenerate} degenerate triangles{example}",
            self.name
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::super::shapes::{box_mesh, quad, uv_sphere};
    use super::*;

    #[test]
    fn box_area_and_closed() {
        let b = box_mesh(Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(b.triangle_count(), 12);
        assert!((b.area() - 2.0 * (2.0 + 3.0 + 6.0)).abs() < 1e-5);
        b.is_closed().unwrap();
    }

    #[test]
    fn open_quad_and_flipped_triangle_are_reported() {
        let q = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
        let e = q.is_closed().unwrap_err();
        assert!(e.contains("4 boundary edges"), "{e}");
        let mut b = box_mesh(Vec3::ZERO, Vec3::ONE);
        b.indices[0].swap(1, 2);
        let e = b.is_closed().unwrap_err();
        assert!(e.contains("3 inconsistently oriented"), "{e}");
    }

    #[test]
    fn welding_handles_unshared_vertices() {
        let b = box_mesh(Vec3::ZERO, Vec3::ONE);
        let mut soup = Mesh {
            name: "soup".into(),
            ..Mesh::default()
        };
        for i in 0..b.triangle_count() {
            let base = soup.positions.len() as u32;
            soup.positions.extend(b.triangle(i));
            soup.indices.push([base, base + 1, base + 2]);
        }
        soup.is_closed().unwrap();
    }

    #[test]
    fn transformed_normals_and_mirror() {
        let s = uv_sphere(Vec3::ZERO, 1.0, 8, 16);
        let t = Transform {
            translate: Vec3::new(1.0, 2.0, 3.0),
            rotate_deg: Vec3::new(10.0, 20.0, 30.0),
            scale: Vec3::new(2.0, 1.0, 0.5),
        };
        let m = s.transformed(&t);
        m.is_closed().unwrap();
        // Normals of an ellipsoid x^2/a^2 + ... : gradient direction.
        let ns = m.normals.as_ref().unwrap();
        let inv = t.matrix().inverse();
        for (p, n) in m.positions.iter().zip(ns) {
            let q = inv.transform_point3(*p);
            let grad_local = q / t.scale;
            let rot = t.rotation();
            let expect = (rot * grad_local).normalize();
            assert!((expect - *n).length() < 1e-4, "{expect:?} {n:?}");
        }
        // Mirror: winding flips so the geometric normal still points outward.
        let mirror = Transform {
            scale: Vec3::new(-1.0, 1.0, 1.0),
            ..Transform::IDENTITY
        };
        let b = box_mesh(Vec3::ZERO, Vec3::ONE).transformed(&mirror);
        let centre = Vec3::new(-0.5, 0.5, 0.5);
        for i in 0..b.triangle_count() {
            let [a, p1, p2] = b.triangle(i);
            let ng = (p1 - a).cross(p2 - a);
            assert!(ng.dot((a + p1 + p2) / 3.0 - centre) > 0.0);
        }
    }

    #[test]
    fn signed_volume_is_exact_far_from_the_origin_and_flips_inside_out() {
        let far = Vec3::splat(1.0e6);
        let b = box_mesh(far, far + Vec3::new(1.0, 2.0, 3.0));
        let v = b.signed_volume();
        assert!((v.volume - 6.0).abs() < 1e-9, "{v:?}");
        assert!(!v.is_inside_out() && !v.is_flat());
        let mut flipped = b.clone();
        for t in &mut flipped.indices {
            t.swap(1, 2);
        }
        let v = flipped.signed_volume();
        assert!((v.volume + 6.0).abs() < 1e-9 && v.is_inside_out(), "{v:?}");
        let s = uv_sphere(Vec3::new(-3.0e4, 0.0, 0.0), 0.5, 64, 128).signed_volume();
        let ball = 4.0 / 3.0 * std::f64::consts::PI * 0.125;
        assert!(s.volume > 0.99 * ball && s.volume < ball, "{s:?}");
        // A quad glued back to back to its mirror image: closed, no volume.
        let mut q = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
        q.indices.extend([[0, 2, 1], [0, 3, 2]]);
        assert!(q.signed_volume().is_flat());
    }

    #[test]
    fn validate_catches_bad_indices() {
        let mut q = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
        q.indices.push([0, 1, 7]);
        assert!(q.validate().unwrap_err().contains("vertex 7"));
    }
}
