//! Recorded demonstrations from files: CSV with a header (`t`, then one column per coordinate)
//! and `.npy` arrays (`T × (1 + d)`, little-endian f64, time in the first column).
//!
//! A path is a file or a folder; a folder contributes its `.csv` and `.npy` files in name
//! order. Every file must hold at least [`MIN_SAMPLES`] samples of the same 2 to 7 coordinates,
//! with finite values and strictly increasing times; anything else is a [`DemoError`] naming
//! the file and, where there is one, the line.

use std::path::{Path, PathBuf};

use crate::demos::{
    DemoError, DemoSet, DemoSource, Layout, MAX_DIM, MIN_DIM, MIN_SAMPLES, Place,
    QUATERNION_NORM_TOLERANCE, Trajectory, sha256_of_files,
};

/// One recorded demonstration as read: times and the coordinate rows, unprocessed.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoFile {
    /// The file.
    pub path: PathBuf,
    /// Coordinates per sample, d.
    pub dim: usize,
    /// The coordinates' names (CSV header without `t`; `c1 … cd` for `.npy`).
    pub columns: Vec<String>,
    /// Whether the names came from a header (CSV) or were made up (`.npy`).
    pub named: bool,
    /// Sample times (s), strictly increasing.
    pub t: Vec<f64>,
    /// Coordinates, `T × d` row-major, finite.
    pub values: Vec<f64>,
    /// Where each sample is in the file (CSV line or `.npy` row, from 1).
    pub lines: Vec<usize>,
}

impl DemoFile {
    /// What the columns mean ([`Layout::of_columns`]; [`Layout::Task`] for `.npy`).
    pub fn layout(&self) -> Layout {
        if self.named {
            Layout::of_columns(&self.columns)
        } else {
            Layout::Task
        }
    }

    /// The place of sample `k` in the file.
    pub fn place(&self, k: usize) -> Place {
        Place {
            path: self.path.clone(),
            line: self.lines[k],
            npy_row: !self.named,
        }
    }

    /// Row `k` of the coordinates.
    pub fn row(&self, k: usize) -> &[f64] {
        &self.values[k * self.dim..(k + 1) * self.dim]
    }
}

/// Demonstration files read together: the same dimension and coordinate names, with the
/// sha256 of their bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoFiles {
    /// The files, in training order.
    pub files: Vec<DemoFile>,
    /// [`sha256_of_files`] of their bytes, in that order.
    pub sha256: String,
}

impl DemoFiles {
    /// Coordinates per sample.
    pub fn dim(&self) -> usize {
        self.files[0].dim
    }

    /// The coordinate names (of the first file with a header, else made up).
    pub fn columns(&self) -> &[String] {
        let named = self
            .files
            .iter()
            .find(|f| f.named)
            .unwrap_or(&self.files[0]);
        &named.columns
    }

    /// What the columns mean (from the first file with a header; [`Layout::Task`] if none has one).
    pub fn layout(&self) -> Layout {
        self.files
            .iter()
            .find(|f| f.named)
            .map_or(Layout::Task, DemoFile::layout)
    }

    /// Checks the quaternion columns (4 to 7) of every row: unit norm to within
    /// [`QUATERNION_NORM_TOLERANCE`]. For files whose layout is [`Layout::Pose`].
    ///
    /// # Errors
    /// [`DemoError::NotUnitQuaternion`] at the first bad row; [`DemoError::InvalidArgument`]
    /// if the files do not have 7 coordinates.
    pub fn check_quaternions(&self) -> Result<(), DemoError> {
        if self.dim() != 7 {
            return Err(DemoError::InvalidArgument(format!(
                "a pose has 7 coordinates (x, y, z, qw, qx, qy, qz); these files have {}",
                self.dim()
            )));
        }
        for f in &self.files {
            for k in 0..f.t.len() {
                let q = &f.row(k)[3..7];
                let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
                if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                    return Err(DemoError::NotUnitQuaternion {
                        at: f.place(k),
                        norm,
                    });
                }
            }
        }
        Ok(())
    }

    /// The demonstrations with each file's rows mapped by `map` (e.g. a pose to its state;
    /// `map` gets the file and returns `T × dim` rows) and made uniform in time
    /// ([`Trajectory::from_samples`]).
    ///
    /// # Errors
    /// The first error of `map`.
    pub fn to_set_with<E>(
        &self,
        dim: usize,
        columns: Vec<String>,
        layout: Layout,
        mut map: impl FnMut(&DemoFile) -> Result<Vec<f64>, E>,
    ) -> Result<DemoSet, E> {
        let demos = self
            .files
            .iter()
            .map(|f| Ok(Trajectory::from_samples(dim, f.t.clone(), map(f)?)))
            .collect::<Result<Vec<_>, E>>()?;
        Ok(DemoSet {
            dim,
            columns,
            layout,
            source: DemoSource::Files(self.files.iter().map(|f| f.path.clone()).collect()),
            sha256: self.sha256.clone(),
            demos,
            labels: self
                .files
                .iter()
                .map(|f| f.path.display().to_string())
                .collect(),
        })
    }

    /// The demonstrations as recorded (coordinates unchanged), made uniform in time.
    pub fn to_set(&self) -> DemoSet {
        let same = |f: &DemoFile| Ok::<_, std::convert::Infallible>(f.values.clone());
        match self.to_set_with(self.dim(), self.columns().to_vec(), self.layout(), same) {
            Ok(set) => set,
            Err(never) => match never {},
        }
    }
}

/// The demonstration files of `paths`: each path a `.csv` or `.npy` file, or a folder whose
/// `.csv` and `.npy` files (in name order) are taken.
///
/// # Errors
/// [`DemoError::NoPaths`], [`DemoError::Io`], [`DemoError::EmptyFolder`] or
/// [`DemoError::UnknownFormat`].
pub fn expand_paths(paths: &[PathBuf]) -> Result<Vec<PathBuf>, DemoError> {
    if paths.is_empty() {
        return Err(DemoError::NoPaths);
    }
    let mut out = Vec::new();
    for path in paths {
        let io = |source| DemoError::Io {
            path: path.clone(),
            source,
        };
        if std::fs::metadata(path).map_err(io)?.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(io)?
                .map(|e| e.map(|e| e.path()).map_err(io))
                .collect::<Result<Vec<_>, _>>()?
                .into_iter()
                .filter(|p| p.is_file() && format_of(p).is_some())
                .collect();
            if found.is_empty() {
                return Err(DemoError::EmptyFolder { path: path.clone() });
            }
            found.sort();
            out.extend(found);
        } else {
            if format_of(path).is_none() {
                return Err(DemoError::UnknownFormat { path: path.clone() });
            }
            out.push(path.clone());
        }
    }
    Ok(out)
}

/// The two file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Csv,
    Npy,
}

fn format_of(path: &Path) -> Option<Format> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "csv" => Some(Format::Csv),
        "npy" => Some(Format::Npy),
        _ => None,
    }
}

/// Reads the demonstration files of `paths` ([`expand_paths`]) and checks that they agree in
/// dimension and coordinate names.
///
/// # Errors
/// The first [`DemoError`] of any file, in order; [`DemoError::DimensionsDiffer`] or
/// [`DemoError::ColumnsDiffer`] between files.
pub fn read_demo_files(paths: &[PathBuf]) -> Result<DemoFiles, DemoError> {
    let paths = expand_paths(paths)?;
    let mut files: Vec<DemoFile> = Vec::with_capacity(paths.len());
    let mut bytes_all = Vec::with_capacity(paths.len());
    for path in &paths {
        let bytes = std::fs::read(path).map_err(|source| DemoError::Io {
            path: path.clone(),
            source,
        })?;
        let file = match format_of(path) {
            Some(Format::Csv) => parse_csv(&bytes, path)?,
            Some(Format::Npy) => parse_npy(&bytes, path)?,
            None => return Err(DemoError::UnknownFormat { path: path.clone() }),
        };
        if let Some(first) = files.first()
            && file.dim != first.dim
        {
            return Err(DemoError::DimensionsDiffer {
                path: file.path,
                dim: file.dim,
                first: first.path.clone(),
                first_dim: first.dim,
            });
        }
        if let Some(named) = files.iter().find(|f| f.named)
            && file.named
            && !same_names(&file.columns, &named.columns)
        {
            return Err(DemoError::ColumnsDiffer {
                path: file.path,
                columns: file.columns.join(","),
                first: named.path.clone(),
                first_columns: named.columns.join(","),
            });
        }
        files.push(file);
        bytes_all.push(bytes);
    }
    let sha256 = sha256_of_files(bytes_all.iter().map(Vec::as_slice));
    Ok(DemoFiles { files, sha256 })
}

fn same_names(a: &[String], b: &[String]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.eq_ignore_ascii_case(y))
}

/// Checks the samples common to both formats: dimension, count, finite values (done by the
/// parsers), increasing times.
fn finish(file: DemoFile) -> Result<DemoFile, DemoError> {
    if !(MIN_DIM..=MAX_DIM).contains(&file.dim) {
        return Err(DemoError::DimensionOutOfRange {
            path: file.path,
            dim: file.dim,
        });
    }
    for k in 1..file.t.len() {
        // Times are finite (checked by the parsers), so `<=` is the negation of `>`.
        if file.t[k] <= file.t[k - 1] {
            return Err(DemoError::TimeNotIncreasing {
                at: file.place(k),
                previous: file.t[k - 1],
                time: file.t[k],
            });
        }
    }
    if file.t.len() < MIN_SAMPLES {
        return Err(DemoError::TooFewSamples {
            path: file.path,
            found: file.t.len(),
        });
    }
    Ok(file)
}

/// Parses a demonstration CSV: a header `t,NAME,…` (1 to 7 names after `t`, distinct), then
/// one row of numbers per sample. Blank lines are skipped; fields may be padded with spaces.
/// `path` names the file in errors.
///
/// ```
/// use std::path::Path;
/// let f = lasa_data::parse_csv(b"t,x,y\n0,1,2\n0.1,0.5,1\n0.2,0,0\n", Path::new("a.csv"))?;
/// assert_eq!((f.dim, f.t.len(), f.row(1)), (2, 3, &[0.5, 1.0][..]));
/// assert_eq!(f.lines, [2, 3, 4]);
/// # Ok::<(), lasa_data::DemoError>(())
/// ```
///
/// # Errors
/// [`DemoError::Header`], [`DemoError::NotANumber`], [`DemoError::NonFinite`],
/// [`DemoError::RowWidth`], [`DemoError::TimeNotIncreasing`], [`DemoError::TooFewSamples`] or
/// [`DemoError::DimensionOutOfRange`], each with the file and line.
pub fn parse_csv(bytes: &[u8], path: &Path) -> Result<DemoFile, DemoError> {
    let at = |line: usize| Place {
        path: path.to_owned(),
        line,
        npy_row: false,
    };
    let text = std::str::from_utf8(bytes).map_err(|e| {
        // The line of the first invalid byte.
        let line = 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        DemoError::Header {
            at: at(line),
            problem: "the file is not UTF-8 text".into(),
        }
    })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let Some((header_line, header)) = lines.next() else {
        return Err(DemoError::Header {
            at: at(1),
            problem: "the file is empty; expected a header `t,x,y,…`".into(),
        });
    };
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_owned()).collect();
    let header_err = |problem: String| DemoError::Header {
        at: at(header_line),
        problem,
    };
    if !names[0].eq_ignore_ascii_case("t") {
        return Err(header_err(format!(
            "`{header}`: the first column must be `t` (time in s), then one column per coordinate"
        )));
    }
    if let Some(k) = names.iter().position(|n| n.is_empty()) {
        return Err(header_err(format!(
            "`{header}`: column {} has no name",
            k + 1
        )));
    }
    if let Some(k) = names
        .iter()
        .position(|n| n.parse::<f64>().is_ok() && !n.eq_ignore_ascii_case("inf"))
    {
        return Err(header_err(format!(
            "`{header}`: column {} is the number `{}`, not a name (is the header missing?)",
            k + 1,
            names[k]
        )));
    }
    for (i, n) in names.iter().enumerate() {
        if names[..i].iter().any(|m| m.eq_ignore_ascii_case(n)) {
            return Err(header_err(format!(
                "`{header}`: column `{n}` appears twice"
            )));
        }
    }
    let dim = names.len() - 1;
    if dim == 0 {
        return Err(header_err(format!(
            "`{header}`: no coordinate column after `t`"
        )));
    }
    let (mut t, mut values, mut rows) = (Vec::new(), Vec::new(), Vec::new());
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(DemoError::RowWidth {
                at: at(line),
                expected: names.len(),
                found: fields.len(),
            });
        }
        for (c, text) in fields.iter().enumerate() {
            let v: f64 = text.parse().map_err(|_| DemoError::NotANumber {
                at: at(line),
                column: c + 1,
                name: names[c].clone(),
                text: (*text).to_owned(),
            })?;
            if !v.is_finite() {
                return Err(DemoError::NonFinite {
                    at: at(line),
                    column: c + 1,
                    name: names[c].clone(),
                    value: v,
                });
            }
            if c == 0 {
                t.push(v);
            } else {
                values.push(v);
            }
        }
        rows.push(line);
    }
    finish(DemoFile {
        path: path.to_owned(),
        dim,
        columns: names[1..].to_vec(),
        named: true,
        t,
        values,
        lines: rows,
    })
}

/// Parses a `.npy` file (format versions 1 to 3) holding a 2-D array of little-endian f64
/// (`<f8`), C or Fortran order, of shape `T × (1 + d)`: time in the first column. The
/// coordinates are named `c1 … cd`. `path` names the file in errors.
///
/// # Errors
/// [`DemoError::Npy`] for another layout, element type or a truncated file; then as
/// [`parse_csv`] for the values (rows counted from 1).
pub fn parse_npy(bytes: &[u8], path: &Path) -> Result<DemoFile, DemoError> {
    let bad = |problem: String| DemoError::Npy {
        path: path.to_owned(),
        problem,
    };
    const MAGIC: &[u8] = b"\x93NUMPY";
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad("no .npy magic string at the start".into()));
    }
    let major = bytes[6];
    let (header_len, start) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return Err(bad(format!("unsupported .npy format version {major}"))),
    };
    let header = bytes
        .get(start..start + header_len)
        .ok_or_else(|| bad("the header is truncated".into()))?;
    let header = std::str::from_utf8(header).map_err(|_| bad("the header is not text".into()))?;
    let value_of = |key: &str| -> Option<&str> {
        let k = header.find(&format!("'{key}'"))?;
        let rest = header[k + key.len() + 2..].trim_start().strip_prefix(':')?;
        Some(rest.trim_start())
    };
    let descr = value_of("descr").ok_or_else(|| bad("the header has no 'descr'".into()))?;
    if !(descr.starts_with("'<f8'") || descr.starts_with("\"<f8\"")) {
        let shown: String = descr.chars().take_while(|&c| c != ',').collect();
        return Err(bad(format!(
            "the element type is {shown}; expected '<f8' (little-endian f64)"
        )));
    }
    let fortran = match value_of("fortran_order") {
        Some(v) if v.starts_with("True") => true,
        Some(v) if v.starts_with("False") => false,
        _ => return Err(bad("the header has no 'fortran_order'".into())),
    };
    let shape_text = value_of("shape")
        .and_then(|v| v.strip_prefix('('))
        .and_then(|v| v.split(')').next())
        .ok_or_else(|| bad("the header has no 'shape'".into()))?;
    let shape: Vec<usize> = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|_| bad(format!("cannot read the shape ({shape_text})")))?;
    let [rows, cols] = shape[..] else {
        return Err(bad(format!(
            "the array has shape ({shape_text}); expected 2-D, T × (1 + d)"
        )));
    };
    let data = &bytes[start + header_len..];
    let needed = rows
        .checked_mul(cols)
        .and_then(|n| n.checked_mul(8))
        .ok_or_else(|| bad("the shape is too large".into()))?;
    if data.len() != needed {
        return Err(bad(format!(
            "the data hold {} bytes; a {rows} × {cols} f64 array needs {needed}",
            data.len()
        )));
    }
    let at_index = |r: usize, c: usize| {
        let i = if fortran { c * rows + r } else { r * cols + c };
        f64::from_le_bytes(data[8 * i..8 * i + 8].try_into().expect("8 bytes"))
    };
    if cols < 2 {
        return Err(DemoError::DimensionOutOfRange {
            path: path.to_owned(),
            dim: cols.saturating_sub(1),
        });
    }
    let dim = cols - 1;
    let names: Vec<String> = std::iter::once("t".to_owned())
        .chain((1..=dim).map(|k| format!("c{k}")))
        .collect();
    let (mut t, mut values) = (Vec::with_capacity(rows), Vec::with_capacity(rows * dim));
    for r in 0..rows {
        for (c, name) in names.iter().enumerate() {
            let v = at_index(r, c);
            if !v.is_finite() {
                return Err(DemoError::NonFinite {
                    at: Place {
                        path: path.to_owned(),
                        line: r + 1,
                        npy_row: true,
                    },
                    column: c + 1,
                    name: name.clone(),
                    value: v,
                });
            }
            if c == 0 {
                t.push(v);
            } else {
                values.push(v);
            }
        }
    }
    finish(DemoFile {
        path: path.to_owned(),
        dim,
        columns: names[1..].to_vec(),
        named: false,
        t,
        values,
        lines: (1..=rows).collect(),
    })
}

/// Writes `rows` (`T × cols` row-major f64) as a version-1 `.npy` file's bytes, C order: the
/// inverse of [`parse_npy`], for tests and tools.
///
/// # Panics
/// If `rows.len()` is not a multiple of `cols`.
#[track_caller]
pub fn npy_bytes(rows: &[f64], cols: usize) -> Vec<u8> {
    assert!(
        cols > 0 && rows.len().is_multiple_of(cols),
        "rows must be T × cols"
    );
    let mut header = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {cols}), }}",
        rows.len() / cols
    );
    // Magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in rows {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}
