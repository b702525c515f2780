//! Demonstration sets from LASA and from files: the same preprocessing as the LASA API, and one
//! clear error, naming the file and the line, for every kind of bad file.

use std::path::{Path, PathBuf};

use lasa_data::{
    DemoError, DemoSet, DemoSource, EndTolerance, Layout, Shape, StartTransient, load, npy_bytes,
    parse_csv, parse_npy, read_demo_files, sha256_of_files,
};

/// A fresh scratch folder.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lasa-demos-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn csv(text: &str) -> Result<lasa_data::DemoFile, DemoError> {
    parse_csv(text.as_bytes(), Path::new("demo.csv"))
}

/// `bytes` with the first `from` replaced by `to`.
fn replace(bytes: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    let at = bytes.windows(from.len()).position(|w| w == from).unwrap();
    [&bytes[..at], to, &bytes[at + from.len()..]].concat()
}

fn message(e: DemoError) -> String {
    e.to_string()
}

/// The generic path gives LASA data exactly the LASA API's trimming and normalisation.
#[test]
fn a_lasa_demo_set_is_preprocessed_bit_for_bit_as_the_lasa_api() {
    for shape in Shape::ALL {
        let data = load(shape).unwrap();
        let set = DemoSet::lasa(shape).unwrap();
        assert_eq!(set.source, DemoSource::Lasa(shape));
        assert_eq!(
            set.sha256,
            sha256_of_files([lasa_data::bundled_bytes(shape)])
        );
        let rule = StartTransient::default();
        let (trimmed, removed) = data.trim_start_transients(&rule).unwrap();
        let (set_trimmed, set_removed) = set.trim_start_transients(&rule).unwrap();
        assert_eq!(removed, set_removed, "{shape}");
        let a = trimmed.normalize().unwrap();
        let b = set_trimmed.normalize().unwrap();
        assert_eq!(a.scale.to_bits(), b.scale.to_bits(), "{shape}");
        assert_eq!(a.origin.to_vec(), b.origin);
        for (d, e) in a.data.demos.iter().zip(&b.set.demos) {
            assert!(
                d.pos_flat() == e.pos && d.vel_flat() == e.vel && d.t == e.t,
                "{shape}"
            );
            assert_eq!(d.dt.to_bits(), e.dt.to_bits());
        }
    }
}

#[test]
fn a_csv_reads_with_its_layout_and_lines() {
    let f = csv("t, x, y, z\n\n0, 1, 2, 3\n0.5, 1, 1, 1\r\n1.0, 0, 0, 0\n").unwrap();
    assert_eq!(
        (f.dim, f.t.clone(), f.lines.clone()),
        (3, vec![0.0, 0.5, 1.0], vec![3, 4, 5])
    );
    assert_eq!(f.layout(), Layout::Cartesian);
    assert_eq!(f.row(0), [1.0, 2.0, 3.0]);
    let joint = csv("t,q1,q2,q3,q4,q5,q6,q7\n0,1,1,1,1,1,1,1\n1,0,0,0,0,0,0,0\n2,0,0,0,0,0,0,0\n");
    assert_eq!(joint.unwrap().layout(), Layout::Joint);
}

#[test]
fn every_bad_csv_gets_one_error_naming_the_file_and_line() {
    let cases: [(&str, &str); 10] = [
        (
            "t,x,y\n0,1,1\n0.1,0,0\n0.1,0,0\n",
            "demo.csv, line 4: time 0.1 s does not come after 0.1 s",
        ),
        (
            "t,x,y\n0,1,1\n0.2,0,0\n0.1,0,0\n",
            "demo.csv, line 4: time 0.1 s does not come after 0.2 s",
        ),
        (
            "t,x,y\n0,1,1\n0.1,NaN,0\n0.2,0,0\n",
            "demo.csv, line 3: column 2 (`x`) is NaN",
        ),
        (
            "t,x,y\n0,1,1\n0.1,0,inf\n0.2,0,0\n",
            "demo.csv, line 3: column 3 (`y`) is inf",
        ),
        (
            "t,x,y\n0,1,1\n0.1,0\n0.2,0,0\n",
            "demo.csv, line 3: 2 values, but the header has 3 columns",
        ),
        (
            "t,x,y\n0,1,1\n0.1,0,0\n",
            "demo.csv: 2 samples; a demonstration needs at least 3",
        ),
        (
            "time,x,y\n0,1,1\n",
            "demo.csv, line 1: bad header: `time,x,y`: the first column must be `t`",
        ),
        ("0,1,1\n0.1,0,0\n", "demo.csv, line 1: bad header"),
        (
            "t,x,x\n0,1,1\n",
            "demo.csv, line 1: bad header: `t,x,x`: column `x` appears twice",
        ),
        (
            "t,x,y\n0,1,one\n",
            "demo.csv, line 2: column 3 (`y`): `one` is not a number",
        ),
    ];
    for (text, want) in cases {
        let err = message(csv(text).unwrap_err());
        assert!(err.contains(want), "{text:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
    let err = message(
        csv("t,a,b,c,d,e,f,g,h\n0,1,1,1,1,1,1,1,1\n1,0,0,0,0,0,0,0,0\n2,0,0,0,0,0,0,0,0\n")
            .unwrap_err(),
    );
    assert!(
        err.contains("8 coordinates after `t`; a demonstration has 2 to 7"),
        "{err}"
    );
    let err = message(csv("t,x\n0,1\n1,0\n2,0\n").unwrap_err());
    assert!(err.contains("1 coordinates"), "{err}");
    assert!(message(csv("").unwrap_err()).contains("the file is empty"));
}

#[test]
fn npy_arrays_read_in_both_orders_and_bad_ones_are_refused() {
    let rows = [0.0, 1.0, 2.0, 0.5, 0.5, 1.0, 1.0, 0.0, 0.0];
    let f = parse_npy(&npy_bytes(&rows, 3), Path::new("a.npy")).unwrap();
    assert_eq!((f.dim, f.t.clone()), (2, vec![0.0, 0.5, 1.0]));
    assert_eq!(f.values, [1.0, 2.0, 0.5, 1.0, 0.0, 0.0]);
    assert_eq!(f.layout(), Layout::Task);
    // The same array in Fortran order (columns stored one after the other).
    let plain = npy_bytes(&rows, 3);
    let header_end = plain.iter().position(|&b| b == b'\n').unwrap() + 1;
    let mut fortran = replace(
        &plain[..header_end],
        b"'fortran_order': False",
        b"'fortran_order': True ",
    );
    let data: Vec<f64> = (0..3)
        .flat_map(|c| (0..3).map(move |r| rows[r * 3 + c]))
        .collect();
    fortran.extend(data.iter().flat_map(|v| v.to_le_bytes()));
    assert_eq!(
        parse_npy(&fortran, Path::new("f.npy")).unwrap(),
        lasa_data::DemoFile {
            path: "f.npy".into(),
            ..f
        }
    );
    let p = Path::new("b.npy");
    let mut nan = rows;
    nan[4] = f64::NAN;
    let err = message(parse_npy(&npy_bytes(&nan, 3), p).unwrap_err());
    assert!(
        err.contains("b.npy, row 2: column 2 (`c1`) is NaN"),
        "{err}"
    );
    let mut back = rows;
    back[6] = 0.25;
    let err = message(parse_npy(&npy_bytes(&back, 3), p).unwrap_err());
    assert!(
        err.contains("b.npy, row 3: time 0.25 s does not come after 0.5 s"),
        "{err}"
    );
    let err = message(parse_npy(&npy_bytes(&rows[..6], 3), p).unwrap_err());
    assert!(err.contains("2 samples"), "{err}");
    let mut short = npy_bytes(&rows, 3);
    short.pop();
    assert!(message(parse_npy(&short, p).unwrap_err()).contains("bytes"));
    let f4 = replace(&npy_bytes(&rows, 3), b"<f8", b"<f4");
    assert!(message(parse_npy(&f4, p).unwrap_err()).contains("'<f4'"));
    assert!(message(parse_npy(b"t,x\n", p).unwrap_err()).contains("magic"));
}

#[test]
fn files_must_agree_and_folders_must_hold_demonstrations() {
    let dir = scratch("agree");
    let a = dir.join("a.csv");
    let b = dir.join("b.csv");
    std::fs::write(&a, "t,x,y\n0,1,1\n1,0.5,0.5\n2,0,0\n").unwrap();
    std::fs::write(&b, "t,x,y,z\n0,1,1,1\n1,0.5,0.5,0.5\n2,0,0,0\n").unwrap();
    let err = message(read_demo_files(&[a.clone(), b.clone()]).unwrap_err());
    assert!(
        err.contains("b.csv has 3 coordinates but") && err.contains("a.csv has 2"),
        "{err}"
    );
    std::fs::write(&b, "t,u,v\n0,1,1\n1,0.5,0.5\n2,0,0\n").unwrap();
    let err = message(read_demo_files(&[a.clone(), b.clone()]).unwrap_err());
    assert!(err.contains("b.csv has columns `u,v`"), "{err}");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::write(empty.join("notes.txt"), "not a demonstration").unwrap();
    let err = message(read_demo_files(std::slice::from_ref(&empty)).unwrap_err());
    assert!(
        err.contains("empty: the folder holds no .csv or .npy file"),
        "{err}"
    );
    let err = message(read_demo_files(&[empty.join("notes.txt")]).unwrap_err());
    assert!(err.contains("notes.txt: not a demonstration file"), "{err}");
    let err = message(read_demo_files(&[dir.join("missing.csv")]).unwrap_err());
    assert!(
        err.contains("cannot read") && err.contains("missing.csv"),
        "{err}"
    );
    assert!(matches!(read_demo_files(&[]), Err(DemoError::NoPaths)));
    // A folder gives its files in name order; a .npy file without names joins named CSVs.
    std::fs::write(&b, "t,x,y\n0,2,1\n1,0.5,0.5\n2,0,0\n").unwrap();
    std::fs::write(
        dir.join("c.npy"),
        npy_bytes(&[0.0, 1.0, 2.0, 1.0, 0.1, 0.1, 2.0, 0.0, 0.0], 3),
    )
    .unwrap();
    let files = read_demo_files(std::slice::from_ref(&dir)).unwrap();
    let names: Vec<_> = files
        .files
        .iter()
        .map(|f| f.path.file_name().unwrap().to_owned())
        .collect();
    assert_eq!(names, ["a.csv", "b.csv", "c.npy"]);
    assert_eq!(files.columns(), ["x", "y"]);
    // The checksum is of the bytes in order.
    let bytes: Vec<Vec<u8>> = files
        .files
        .iter()
        .map(|f| std::fs::read(&f.path).unwrap())
        .collect();
    assert_eq!(
        files.sha256,
        sha256_of_files(bytes.iter().map(Vec::as_slice))
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn ends_farther_apart_than_the_tolerance_name_both_demonstrations() {
    let dir = scratch("ends");
    let a = dir.join("a.csv");
    let b = dir.join("b.csv");
    std::fs::write(&a, "t,x,y\n0,1,1\n1,0.5,0.5\n2,0,0\n").unwrap();
    std::fs::write(&b, "t,x,y\n0,1,-1\n1,0.5,-0.5\n2,0.1,0\n").unwrap();
    let set = read_demo_files(&[a, b]).unwrap().to_set();
    let err = set.check_common_end(EndTolerance::default()).unwrap_err();
    let text = message(err);
    assert!(
        text.contains("a.csv and") && text.contains("b.csv end 0.100000 apart"),
        "{text}"
    );
    set.check_common_end(EndTolerance::new(0.2).unwrap())
        .unwrap();
    assert!(EndTolerance::new(f64::NAN).is_err() && EndTolerance::new(-1.0).is_err());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn uneven_time_steps_are_resampled_and_velocities_differentiate_positions() {
    // x = t² sampled at uneven times over [0, 2].
    let t = vec![0.0, 0.3, 0.5, 1.1, 1.6, 2.0];
    let pos: Vec<f64> = t.iter().flat_map(|&s: &f64| [s * s, -s]).collect();
    let tr = lasa_data::Trajectory::from_samples(2, t, pos);
    assert!(tr.resampled);
    assert_eq!(tr.len(), 6);
    assert!((tr.dt - 0.4).abs() < 1e-15);
    for k in 0..6 {
        let s = 0.4 * k as f64;
        assert!((tr.t[k] - s).abs() < 1e-12);
        assert!(
            (tr.point(k)[1] + s).abs() < 1e-12,
            "linear coordinate exact"
        );
    }
    // Central differences of the (exactly linear) second coordinate are −1; the last is zero.
    for k in 0..5 {
        assert!((tr.vel[2 * k + 1] + 1.0).abs() < 1e-12);
    }
    assert_eq!(&tr.vel[10..], [0.0, 0.0]);
    // Uniform times are kept as they are.
    let u = lasa_data::Trajectory::from_samples(1, vec![0.0, 0.1, 0.2], vec![2.0, 1.0, 0.0]);
    assert!(!u.resampled && u.pos == [2.0, 1.0, 0.0]);
    assert!((u.vel[0] + 10.0).abs() < 1e-12 && (u.vel[1] + 10.0).abs() < 1e-12);
}

#[test]
fn pose_files_need_unit_quaternions() {
    let good = "t,x,y,z,qw,qx,qy,qz\n0,1,0,0,1,0,0,0\n1,0.5,0,0,0.7071068,0.7071068,0,0\n2,0,0,0,0,1,0,0\n";
    let dir = scratch("pose");
    let p = dir.join("p.csv");
    std::fs::write(&p, good).unwrap();
    let files = read_demo_files(std::slice::from_ref(&p)).unwrap();
    assert_eq!(files.layout(), Layout::Pose);
    files.check_quaternions().unwrap();
    std::fs::write(&p, good.replace("0.7071068,0.7071068", "0.8,0.8")).unwrap();
    let err = message(
        read_demo_files(&[p])
            .unwrap()
            .check_quaternions()
            .unwrap_err(),
    );
    assert!(
        err.contains("p.csv, line 3: the quaternion") && err.contains("norm 1.131"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn an_initial_rest_is_trimmed_and_a_still_demonstration_keeps_three_samples() {
    // Ten samples held still (within 1e-4 of the first), then a reach to the origin.
    let mut text = String::from("t,x,y\n");
    for k in 0..10 {
        text.push_str(&format!(
            "{},{},1\n",
            0.1 * k as f64,
            1.0 + 1e-4 * (k % 2) as f64
        ));
    }
    for k in 1..=20 {
        let x = 1.0 - k as f64 / 20.0;
        text.push_str(&format!("{},{x},{x}\n", 0.9 + 0.1 * k as f64));
    }
    let dir = scratch("rest");
    let p = dir.join("rest.csv");
    std::fs::write(&p, text).unwrap();
    let set = read_demo_files(std::slice::from_ref(&p)).unwrap().to_set();
    let (trimmed, removed) = set
        .trim_initial_rest(lasa_data::INITIAL_REST_FRACTION)
        .unwrap();
    assert_eq!(removed, [9]);
    assert_eq!(trimmed.demos[0].len(), 21);
    assert!(
        trimmed.demos[0].t[0].abs() < 1e-12 && (trimmed.demos[0].start()[0] - 1.0001).abs() < 1e-12
    );
    // Nothing to trim with a threshold of 0 (no sample repeats the first exactly).
    assert_eq!(set.trim_initial_rest(0.0).unwrap().1, [0]);
    assert!(set.trim_initial_rest(1.0).is_err() && set.trim_initial_rest(f64::NAN).is_err());
    let _ = std::fs::remove_dir_all(dir);
}
