//! BLAKE3 digests of float arrays, for the `Debug` forms that make up the
//! render identity's scene hash ([`crate::render::identity::scene_hash`]).
//!
//! Formatting every value of a density grid as decimal text took 3.3 s for a
//! 256^3 grid on the project's VM (most of a small render's wall time); a
//! digest of the bit patterns says the same (equal digests: bitwise equal
//! data, `-0.0` and `0.0` differ, so do NaN payloads) at memory speed.

/// BLAKE3 of the little-endian bit patterns of `values`, in order.
pub fn f32_digest(values: &[f32]) -> blake3::Hash {
    let mut h = blake3::Hasher::new();
    let mut buf = [0u8; 4096];
    for chunk in values.chunks(buf.len() / 4) {
        for (b, v) in buf.chunks_exact_mut(4).zip(chunk) {
            b.copy_from_slice(&v.to_bits().to_le_bytes());
        }
        h.update(&buf[..4 * chunk.len()]);
    }
    h.finalize()
}

/// A `Debug`-printable summary of a float array: its length and digest.
pub struct F32Summary<'a>(pub &'a [f32]);

impl std::fmt::Debug for F32Summary<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "[{} f32, blake3 {}]",
            self.0.len(),
            f32_digest(self.0).to_hex()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digest_sees_every_bit_and_the_order() {
        let a: Vec<f32> = (0..5000).map(|i| i as f32 * 0.25).collect();
        let base = f32_digest(&a);
        assert_eq!(base, f32_digest(&a.clone()));
        let mut b = a.clone();
        b[4321] = f32::from_bits(b[4321].to_bits() ^ 1);
        assert_ne!(base, f32_digest(&b));
        let mut c = a.clone();
        c.swap(0, 1);
        assert_ne!(base, f32_digest(&c));
        assert_ne!(f32_digest(&[0.0]), f32_digest(&[-0.0]));
        assert_ne!(f32_digest(&a[..4999]), base);
        let s = format!("{:?}", F32Summary(&a));
        assert!(
            s.starts_with("[5000 f32, blake3 ") && s.len() == 18 + 64 + 1,
            "{s}"
        );
    }
}
