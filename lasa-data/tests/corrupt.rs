//! Damaged input must give a typed error naming the file, never a panic, and never silently
//! different data.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use lasa_data::{LasaError, Shape, ShapeData, load_file, parse_mat};
use matrw::{matfile, matvar, save_matfile_v7};
use proptest::prelude::*;

const LABEL: &str = "corrupt/Sshape.mat";

fn original_bytes() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| std::fs::read(lasa_data::bundled_path(lasa_data::Shape::Sshape)).unwrap())
}

fn original_data() -> &'static ShapeData {
    static DATA: OnceLock<ShapeData> = OnceLock::new();
    DATA.get_or_init(|| parse_mat(original_bytes(), Shape::Sshape, LABEL).unwrap())
}

fn flipped(byte: usize, bit: u8) -> Vec<u8> {
    let mut b = original_bytes().to_vec();
    b[byte] ^= 1 << bit;
    b
}

/// The error names the file it came from.
fn assert_names_file(err: &LasaError) {
    let msg = err.to_string();
    assert!(msg.contains(LABEL), "error does not name the file: {msg}");
}

fn assert_not_mat5(bytes: &[u8]) {
    match parse_mat(bytes, Shape::Sshape, LABEL) {
        Err(e @ LasaError::NotMat5 { .. }) => assert_names_file(&e),
        other => panic!("expected NotMat5, got {other:?}"),
    }
}

#[test]
fn the_undamaged_file_parses() {
    assert_eq!(original_data().demos.len(), 7);
}

#[test]
fn every_truncation_in_the_header_and_tags_is_an_error() {
    // All lengths through the header, the first element and the second element's tag.
    for len in 0..200 {
        let r = parse_mat(&original_bytes()[..len], Shape::Sshape, LABEL);
        let err = r.expect_err("truncated file accepted");
        assert_names_file(&err);
    }
}

#[test]
fn cutting_after_the_first_variable_is_a_layout_error() {
    // Offset 179 is the boundary between the `dt` element and the `demos` element: the
    // container is sound but a variable is missing.
    match parse_mat(&original_bytes()[..179], Shape::Sshape, LABEL) {
        Err(LasaError::Layout { problem, .. }) => assert!(problem.contains("demos"), "{problem}"),
        other => panic!("expected Layout, got {other:?}"),
    }
}

#[test]
fn every_bit_of_magic_version_endian_and_tags_is_checked() {
    let bytes: Vec<usize> = (0..19) // "MATLAB 5.0 MAT-file"
        .chain(116..136) // subsystem offset, version, endian, first tag
        .chain(179..187) // second tag
        .collect();
    for byte in bytes {
        for bit in 0..8 {
            assert_not_mat5(&flipped(byte, bit));
        }
    }
}

#[test]
fn every_bit_of_the_first_compressed_stream_is_checked() {
    // The `dt` element's zlib stream (43 bytes): header check bits, deflate data, Adler-32.
    // Flips in the unused padding bits of the last deflate byte change nothing, so the
    // property is "error, or the very same data".
    let mut rejected = 0;
    for byte in 136..179 {
        for bit in 0..8 {
            match parse_mat(&flipped(byte, bit), Shape::Sshape, LABEL) {
                Err(e) => {
                    assert_names_file(&e);
                    rejected += 1;
                }
                Ok(data) => assert_eq!(&data, original_data(), "flip {byte}:{bit} changed data"),
            }
        }
    }
    assert!(
        rejected >= 43 * 8 - 7,
        "only {rejected} of {} flips rejected",
        43 * 8
    );
}

#[test]
fn not_a_mat_file() {
    let readme = std::fs::read(lasa_files_a::dir().join("README.md")).unwrap();
    assert_not_mat5(&readme);
    assert_not_mat5(&[]);
    let mut v73 = original_bytes().to_vec();
    v73[7..10].copy_from_slice(b"7.3");
    assert_not_mat5(&v73);
}

fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lasa-data-test-{}-{name}", std::process::id()))
}

fn layout_problem(path: &Path) -> String {
    let r = load_file(path, Shape::Line);
    let _ = std::fs::remove_file(path);
    match r {
        Err(LasaError::Layout { path: p, problem }) => {
            assert_eq!(p, path);
            problem
        }
        other => panic!("expected Layout, got {other:?}"),
    }
}

#[test]
fn valid_mat_files_without_the_lasa_layout() {
    for compress in [false, true] {
        let path = temp_path(&format!("no-dt-{compress}.mat"));
        save_matfile_v7(path.to_str().unwrap(), matfile!(x: matvar!(1.0)), compress).unwrap();
        assert!(layout_problem(&path).contains("`dt`"));

        let path = temp_path(&format!("demos-number-{compress}.mat"));
        let mat = matfile!(dt: matvar!(0.01), demos: matvar!(3.0));
        save_matfile_v7(path.to_str().unwrap(), mat, compress).unwrap();
        assert!(layout_problem(&path).contains("not a cell array"));

        let path = temp_path(&format!("demos-bad-struct-{compress}.mat"));
        let mat = matfile!(dt: matvar!(0.01), demos: matvar!([{ pos: 1.0 }, 2.0]));
        save_matfile_v7(path.to_str().unwrap(), mat, compress).unwrap();
        let problem = layout_problem(&path);
        assert!(problem.contains("demos{1}.pos"), "{problem}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn truncated_copies_are_errors(frac in 0.0f64..1.0) {
        let full = original_bytes().len();
        let len = ((full as f64) * frac) as usize;
        let err = parse_mat(&original_bytes()[..len.min(full - 1)], Shape::Sshape, LABEL);
        prop_assert!(err.is_err());
    }

    #[test]
    fn bit_flipped_copies_are_errors_or_identical(pos in 0.0f64..1.0, bit in 0u8..8) {
        let byte = ((original_bytes().len() as f64) * pos) as usize;
        match parse_mat(&flipped(byte, bit), Shape::Sshape, LABEL) {
            Err(e) => prop_assert!(e.to_string().contains(LABEL)),
            // Only free text (bytes 19..116 of the header) or deflate padding bits may be
            // flipped without consequence, and then the data must be unchanged.
            Ok(data) => prop_assert_eq!(&data, original_data()),
        }
    }

    #[test]
    fn bursts_of_flips_never_panic(start in 0.0f64..1.0, mask in any::<[u8; 16]>()) {
        let mut b = original_bytes().to_vec();
        let at = ((b.len() - 16) as f64 * start) as usize;
        for (x, m) in b[at..at + 16].iter_mut().zip(mask) {
            *x ^= m;
        }
        if let Ok(data) = parse_mat(&b, Shape::Sshape, LABEL) {
            prop_assert_eq!(&data, original_data());
        }
    }
}

#[test]
fn inputs_on_which_matrw_alone_panics_are_plain_errors_here() {
    // Why the container check exists: matrw 0.1.4 panics on these (a file cut inside a
    // compressed element; a 126-byte header stub). The loader returns errors instead.
    for len in [126, 140, 200, 100_000] {
        let cut = &original_bytes()[..len];
        let matrw_alone = std::panic::catch_unwind(|| matrw::load_matfile_from_u8(cut).is_ok());
        assert!(
            matrw_alone.is_err(),
            "matrw no longer panics at length {len}"
        );
        assert_not_mat5(cut);
    }
}
