//! Model files: round trip, atomic writes, and typed errors for bad files.

use diffeo_ds::{DataRecord, DataSource, DsError, Frame, JacobianMode, Normalization, SavedModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::random_ds;

/// A well-formed sha256 (of nothing in particular).
const SHA: &str = "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08";

/// The file's text without its `"checksum": ...` line (and the comma before it).
fn without_checksum(text: &str) -> String {
    let at = text.find(",\n  \"checksum\"").expect("a checksum line");
    let end = at + 2 + text[at + 2..].find('\n').expect("line end");
    format!("{}{}", &text[..at], &text[end..])
}

/// Every number of the two models is the same bit pattern, and f agrees bit for bit.
fn assert_bit_identical(a: &SavedModel, b: &SavedModel, what: &str) {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (fa, fb) = (a.ds.flow(), b.ds.flow());
    assert_eq!(
        bits(fa.field().params()),
        bits(fb.field().params()),
        "{what}"
    );
    assert_eq!(fa.field().spec(), fb.field().spec(), "{what}");
    assert_eq!(fa.integration(), fb.integration(), "{what}");
    assert_eq!(fa.pin().map(bits), fb.pin().map(bits), "{what}");
    assert_eq!(bits(a.ds.target()), bits(b.ds.target()), "{what}");
    assert_eq!(
        bits(a.ds.latent().gain()),
        bits(b.ds.latent().gain()),
        "{what}"
    );
    assert_eq!(a.normalization, b.normalization, "{what}");
    assert_eq!(a.data, b.data, "{what}");
    let speed = |m: &SavedModel| m.ds.speed_network().map(|n| (*n.spec(), bits(n.params())));
    assert_eq!(speed(a), speed(b), "{what}");
    for x in [[0.3, 0.1], [-0.4, 0.2]] {
        let (va, vb) = (
            a.ds.velocity(&x, JacobianMode::Tangent).unwrap(),
            b.ds.velocity(&x, JacobianMode::Tangent).unwrap(),
        );
        assert_eq!(bits(&va), bits(&vb), "{what}");
    }
}

/// 1 000 single-byte corruptions of a saved model, one at a time: each load is a typed error
/// or the very same model, never a panic or a silently different model. Most flips hit the
/// digits of a parameter, where the checksum is what catches them.
#[test]
fn every_flipped_byte_is_an_error_or_the_same_model() {
    let model = SavedModel {
        ds: random_ds(2, 9, 10, vec![0.05, -0.02]),
        normalization: Some(Normalization {
            scale: 97.2,
            offset: vec![1.0, -2.0],
            unit: "mm".into(),
        }),
        data: Some(DataRecord {
            source: DataSource::Lasa {
                shape: "Worm".into(),
            },
            sha256: SHA.into(),
            dim: 2,
            frame: Frame::Task,
        }),
    };
    let d = sub("flips");
    let good = d.join("flip-original.json");
    model.save(&good).unwrap();
    let original = SavedModel::load(&good).unwrap();
    assert_bit_identical(&model, &original, "round trip");
    let bytes = std::fs::read(&good).unwrap();
    let path = d.join("flip.json");
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let (mut errors, mut same, mut mismatches) = (0, 0, 0);
    for k in 0..1000 {
        let at = rng.random_range(0..bytes.len());
        let mut damaged = bytes.clone();
        damaged[at] ^= rng.random_range(1..=255u8);
        std::fs::write(&path, &damaged).unwrap();
        match SavedModel::load(&path) {
            Ok(m) => {
                assert_bit_identical(&original, &m, &format!("flip {k} at byte {at}"));
                same += 1;
            }
            Err(e) => {
                if let DsError::ChecksumMismatch { path: p, .. } = &e {
                    assert_eq!(p, &path);
                    assert!(e.to_string().contains("flip.json"), "{e}");
                    mismatches += 1;
                }
                errors += 1;
            }
        }
    }
    assert_eq!(errors + same, 1000);
    eprintln!(
        "1000 byte flips: {errors} typed errors ({mismatches} checksum mismatches), {same} identical models"
    );
    assert!(mismatches > 0, "no flip reached the checksum");
    // Most flips above break the JSON. Changing one digit into another keeps it valid far more
    // often; nearly all such changes alter a number and must be caught by the checksum (a
    // 17th significant digit may change without changing the double: the same model).
    let digits: Vec<usize> = (0..bytes.len())
        .filter(|&i| bytes[i].is_ascii_digit())
        .collect();
    let (mut mismatches, mut same) = (0, 0);
    for k in 0..1000 {
        let at = digits[rng.random_range(0..digits.len())];
        let mut damaged = bytes.clone();
        damaged[at] = b'0' + (damaged[at] - b'0' + rng.random_range(1..10u8)) % 10;
        std::fs::write(&path, &damaged).unwrap();
        match SavedModel::load(&path) {
            Ok(m) => {
                assert_bit_identical(&original, &m, &format!("digit {k} at byte {at}"));
                same += 1;
            }
            Err(DsError::ChecksumMismatch { .. }) => mismatches += 1,
            Err(_) => {}
        }
    }
    eprintln!("1000 digit changes: {mismatches} checksum mismatches, {same} identical models");
    assert!(mismatches > 900, "{mismatches} checksum mismatches");
}

/// A version-1 file (no checksum) is refused with the way forward in the message; the
/// explicit legacy path reads it, and saving writes version 2.
#[test]
fn version_one_files_need_the_explicit_path() {
    let model = SavedModel {
        ds: random_ds(2, 4, 10, vec![0.0, 0.1]),
        normalization: None,
        data: None,
    };
    let d = sub("v1");
    let v2 = d.join("v2.json");
    model.save(&v2).unwrap();
    let text = std::fs::read_to_string(&v2).unwrap();
    let v1_text = without_checksum(&text).replacen("\"version\": 2", "\"version\": 1", 1);
    let v1 = d.join("v1.json");
    std::fs::write(&v1, &v1_text).unwrap();
    match SavedModel::load(&v1) {
        Err(DsError::ModelFile { reason, .. }) => {
            assert!(reason.contains("version 1 has no checksum"), "{reason}");
            assert!(reason.contains("upgrade-model"), "{reason}");
        }
        other => panic!("expected a model-file error, got {other:?}"),
    }
    let legacy = SavedModel::load_unverified_v1(&v1).unwrap();
    assert_bit_identical(&model, &legacy, "legacy load");
    assert!(SavedModel::load_unverified_v1(&v2).is_err());
    legacy.save(&v1).unwrap();
    assert_bit_identical(&model, &SavedModel::load(&v1).unwrap(), "upgraded");
}

/// A changed digit that keeps the JSON valid is a checksum mismatch naming the file.
#[test]
fn a_changed_digit_is_a_checksum_mismatch() {
    let model = SavedModel {
        ds: random_ds(2, 2, 10, vec![0.0, 0.0]),
        normalization: None,
        data: None,
    };
    let d = sub("digit");
    let p = d.join("digit.json");
    model.save(&p).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    // The first parameter's last digit, changed.
    let at = text.find("\"params\": [").unwrap();
    let end = at + text[at..].find(",\n").unwrap();
    let last = text.as_bytes()[end - 1];
    let changed = if last == b'1' { '2' } else { '1' };
    let edited = format!("{}{changed}{}", &text[..end - 1], &text[end..]);
    std::fs::write(&p, edited).unwrap();
    match SavedModel::load(&p) {
        Err(e @ DsError::ChecksumMismatch { .. }) => {
            assert!(e.to_string().contains("digit.json"), "{e}")
        }
        other => panic!("expected a checksum mismatch, got {other:?}"),
    }
}

fn dir() -> std::path::PathBuf {
    sub("")
}

/// A scratch directory of its own per test (the round-trip test checks its directory for
/// temporary files, which other tests' saves create for a moment).
fn sub(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir()
        .join(format!("diffeo-ds-test-{}", std::process::id()))
        .join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_learned_speed_round_trips_bit_for_bit() {
    let ds = random_ds(2, 5, 10, vec![0.05, -0.02])
        .with_speed(crate::gradient::random_speed(3))
        .unwrap();
    let model = SavedModel {
        ds,
        normalization: None,
        data: None,
    };
    let path = sub("speed").join("model.json");
    model.save(&path).unwrap();
    let back = SavedModel::load(&path).unwrap();
    assert!(back.ds.speed_network().is_some());
    assert_bit_identical(&model, &back, "learned speed");
}

#[test]
fn save_load_round_trip_reproduces_f_bit_for_bit() {
    let model = SavedModel {
        ds: random_ds(2, 21, 10, vec![0.05, -0.02]),
        normalization: Some(Normalization {
            scale: 97.2,
            offset: vec![0.0, 0.0],
            unit: "mm".into(),
        }),
        data: None,
    };
    let path = dir().join("roundtrip.json");
    model.save(&path).unwrap();
    let back = SavedModel::load(&path).unwrap();
    assert_eq!(back.normalization, model.normalization);
    for mode in JacobianMode::ALL {
        let (a, b) = (
            model.ds.velocity(&[0.3, 0.1], mode).unwrap(),
            back.ds.velocity(&[0.3, 0.1], mode).unwrap(),
        );
        assert!(
            a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{mode}: {a:?} vs {b:?}"
        );
    }
    // No temporary file is left beside the model.
    let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn bad_files_are_typed_errors() {
    let d = sub("bad");
    let model = SavedModel {
        ds: random_ds(2, 2, 10, vec![0.0, 0.0]),
        normalization: None,
        data: None,
    };
    let good = d.join("good.json");
    model.save(&good).unwrap();
    let text = std::fs::read_to_string(&good).unwrap();

    let missing = d.join("missing.json");
    assert!(matches!(
        SavedModel::load(&missing),
        Err(DsError::Io { .. })
    ));

    let cases = [
        (
            "truncated",
            text[..text.len() / 2].to_string(),
            "invalid JSON",
        ),
        (
            "version",
            text.replacen("\"version\": 2", "\"version\": 99", 1),
            "version",
        ),
        (
            "format",
            text.replacen("odemorph-diffeo-ds", "something-else", 1),
            "format",
        ),
        (
            "no checksum",
            without_checksum(&text),
            "checksum field is missing",
        ),
    ];
    for (name, contents, needle) in cases {
        assert_ne!(
            contents, text,
            "{name}: the corruption must change the file"
        );
        let p = d.join(format!("{name}.json"));
        std::fs::write(&p, contents).unwrap();
        match SavedModel::load(&p) {
            Err(DsError::ModelFile { reason, .. }) => {
                assert!(reason.contains(needle), "{name}: {reason}")
            }
            other => panic!("{name}: expected a model-file error, got {other:?}"),
        }
    }
}

/// The data record round-trips, is covered by the checksum, and must fit the model; a file
/// without one (saved before records existed) loads with none.
#[test]
fn the_data_record_round_trips_under_the_checksum_and_must_fit_the_model() {
    let d = sub("record");
    let pose = Frame::Pose {
        target_orientation: [0.5, 0.5, -0.5, 0.5],
    };
    let record = DataRecord {
        source: DataSource::Files {
            names: vec!["demos/a.csv".into(), "demos/b.csv".into()],
        },
        sha256: SHA.into(),
        dim: 6,
        frame: pose.clone(),
    };
    let model = SavedModel {
        ds: random_ds(6, 3, 6, vec![0.0; 6]),
        normalization: None,
        data: Some(record.clone()),
    };
    let path = d.join("pose.json");
    model.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.contains("\"kind\": \"files\"") && text.contains("\"kind\": \"pose\""),
        "{text}"
    );
    assert_eq!(SavedModel::load(&path).unwrap().data, Some(record.clone()));
    // Changing the record is a checksum mismatch, like changing a parameter.
    std::fs::write(&path, text.replace("demos/b.csv", "demos/c.csv")).unwrap();
    assert!(matches!(
        SavedModel::load(&path),
        Err(DsError::ChecksumMismatch { .. })
    ));
    // A record that does not fit the model is refused, whatever its checksum.
    let refuse = |record: DataRecord, dim: usize, needle: &str| {
        let m = SavedModel {
            ds: random_ds(dim, 3, 6, vec![0.0; dim]),
            normalization: None,
            data: Some(record),
        };
        let p = d.join("bad.json");
        m.save(&p).unwrap();
        match SavedModel::load(&p) {
            Err(DsError::ModelFile { reason, .. }) => assert!(reason.contains(needle), "{reason}"),
            other => panic!("expected a model-file error, got {other:?}"),
        }
    };
    refuse(
        DataRecord {
            dim: 3,
            ..record.clone()
        },
        6,
        "says dimension 3",
    );
    refuse(
        DataRecord {
            dim: 3,
            ..record.clone()
        },
        3,
        "a pose frame has dimension 6",
    );
    refuse(
        DataRecord {
            dim: 3,
            frame: Frame::Joint,
            ..record.clone()
        },
        3,
        "joint frame has dimension 7",
    );
    refuse(
        DataRecord {
            sha256: "abc".into(),
            ..record.clone()
        },
        6,
        "64 lower-case hex",
    );
    refuse(
        DataRecord {
            frame: Frame::Pose {
                target_orientation: [1.0, 1.0, 0.0, 0.0],
            },
            ..record.clone()
        },
        6,
        "not a unit quaternion",
    );
    // Without a record the file has no `data` key, exactly as files saved before it existed.
    let bare = SavedModel {
        data: None,
        ..model
    };
    bare.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(!text.contains("\"data\""));
    assert_eq!(SavedModel::load(&path).unwrap().data, None);
}
