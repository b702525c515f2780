//! An uncompressed copy of a real file: no checksum protects it, so damaged array headers
//! reach `matrw`, which panics on some of them. The loader must still return an error.

use std::io::Read;
use std::sync::OnceLock;

use lasa_data::{LasaError, Shape, parse_mat};
use proptest::prelude::*;

/// Sshape.mat with every compressed element replaced by its inflated miMATRIX element.
fn uncompressed() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let b = std::fs::read(lasa_data::bundled_path(lasa_data::Shape::Sshape)).unwrap();
        let mut out = b[..128].to_vec();
        let mut off = 128;
        while off < b.len() {
            assert_eq!(u32::from_le_bytes(b[off..off + 4].try_into().unwrap()), 15);
            let n = u32::from_le_bytes(b[off + 4..off + 8].try_into().unwrap()) as usize;
            let mut z = flate2::read::ZlibDecoder::new(&b[off + 8..off + 8 + n]);
            z.read_to_end(&mut out).unwrap();
            off += 8 + n;
        }
        out
    })
}

#[test]
fn the_uncompressed_copy_reads_the_same_data() {
    let a = parse_mat(uncompressed(), Shape::Sshape, "u.mat").unwrap();
    let b = lasa_data::load(Shape::Sshape).unwrap();
    assert_eq!(a, b);
}

#[test]
fn a_panic_inside_matrw_becomes_an_error() {
    // Flipping bit 2 of byte 136 turns the `dt` array's class into one matrw does not
    // implement; matrw panics ("not implemented") and the loader reports it.
    let mut b = uncompressed().to_vec();
    b[136] ^= 1 << 2;
    match parse_mat(&b, Shape::Sshape, "u.mat") {
        Err(LasaError::NotMat5 { problem, .. }) => {
            assert!(problem.contains("panicked"), "{problem}")
        }
        other => panic!("expected NotMat5, got {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Without a checksum a flipped number may go unnoticed (Ok with other data); the
    /// property is that nothing panics and any data returned has the LASA layout.
    #[test]
    fn flips_in_array_headers_never_panic(byte in 128usize..2048, bit in 0u8..8) {
        let mut b = uncompressed().to_vec();
        b[byte] ^= 1 << bit;
        if let Ok(data) = parse_mat(&b, Shape::Sshape, "u.mat") {
            for d in &data.demos {
                prop_assert!(!d.is_empty());
                prop_assert_eq!(d.vel.len(), d.len());
                prop_assert!(d.pos.iter().flatten().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn truncations_never_panic(frac in 0.0f64..1.0) {
        let len = (uncompressed().len() as f64 * frac) as usize;
        prop_assert!(parse_mat(&uncompressed()[..len], Shape::Sshape, "u.mat").is_err());
    }
}
