//! The demonstrations a model trains on and is scored against, from LASA or from recorded
//! files, through one path: read ([`lasa_data::DemoSet::lasa`],
//! [`lasa_data::read_demo_files`]), map poses to their state (p, r), check the common end
//! point, trim start transients, then normalise for training or map into a saved model's
//! coordinates for scoring. What the model records of them is a [`DataRecord`].

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use diffeo_ds::pose::{self, PoseFrame, Quaternion};
use diffeo_ds::{DataRecord, DataSource, Frame, Normalization};
use lasa_data::{
    DemoFiles, DemoSet, DemoSource, EndTolerance, Layout, NormalizedSet, Shape, StartTransient,
};

/// What the coordinates of demonstration files mean (`--frame`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum FrameChoice {
    /// From the CSV header: `t,x,y,z` cartesian, `t,q1,…,q7` joint, `t,x,y,z,qw,qx,qy,qz` pose,
    /// anything else (and every `.npy` file) task.
    #[default]
    Auto,
    /// Task coordinates in the data's own units.
    Task,
    /// x, y, z in metres in the robot's base frame (3 columns).
    Cartesian,
    /// Joint angles q1 … q7 in radians (7 columns).
    Joint,
    /// x, y, z (m) and a unit quaternion qw, qx, qy, qz (7 columns).
    Pose,
}

/// How recorded files are read.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FileOptions {
    /// What the columns mean.
    pub frame: FrameChoice,
    /// How far apart the demonstrations' ends may be (checked for training only).
    pub end_tolerance: EndTolerance,
}

/// Demonstrations in data units (trimmed of start transients) with what a model trained on
/// them records.
#[derive(Debug, Clone)]
pub struct Demonstrations {
    /// The demonstrations (for a pose: the state (p, r), r about the record's orientation).
    pub set: DemoSet,
    /// Source, sha256, dimension and frame.
    pub record: DataRecord,
    /// Samples removed from the start of each demonstration (for files: an initial rest, then a
    /// start transient).
    pub trimmed: Vec<usize>,
}

impl Demonstrations {
    /// A LASA shape, as every LASA experiment preprocesses it.
    ///
    /// # Errors
    /// A missing or damaged data file.
    pub fn lasa(shape: Shape) -> Result<Self> {
        let set = DemoSet::lasa(shape).with_context(|| format!("loading shape {shape}"))?;
        Self::finish(set, Frame::Task)
    }

    /// Recorded files (each path a `.csv` or `.npy` file or a folder of them), for training:
    /// the ends must agree within `options.end_tolerance`.
    ///
    /// # Errors
    /// A [`lasa_data::DemoError`] naming the file and line; a frame that does not fit the columns.
    pub fn from_files(paths: &[PathBuf], options: &FileOptions) -> Result<Self> {
        let files = lasa_data::read_demo_files(paths)?;
        let (set, frame) = files_to_set(&files, options.frame, None)?;
        set.check_common_end(options.end_tolerance)?;
        Self::finish(set, frame)
    }

    /// Recorded files read as the data of `record` were (its frame and, for a pose, its target
    /// orientation), to score a model against; the ends are not checked (the model's target
    /// is fixed).
    ///
    /// # Errors
    /// As [`Demonstrations::from_files`].
    pub fn files_like(
        paths: &[PathBuf],
        record: Option<&DataRecord>,
        frame: FrameChoice,
    ) -> Result<Self> {
        let files = lasa_data::read_demo_files(paths)?;
        let (choice, orientation) = match record.map(|r| &r.frame) {
            None => (frame, None),
            Some(Frame::Task) => (FrameChoice::Task, None),
            Some(Frame::Cartesian) => (FrameChoice::Cartesian, None),
            Some(Frame::Joint) => (FrameChoice::Joint, None),
            Some(Frame::Pose { target_orientation }) => {
                (FrameChoice::Pose, Some(*target_orientation))
            }
        };
        let (set, frame) = files_to_set(&files, choice, orientation)?;
        Self::finish(set, frame)
    }

    fn finish(set: DemoSet, frame: Frame) -> Result<Self> {
        // Recordings often begin with the hand held still; LASA's do not (and keep their
        // published preprocessing).
        let (set, rest) = match set.source {
            DemoSource::Lasa(_) => {
                let none = vec![0; set.len()];
                (set, none)
            }
            DemoSource::Files(_) => set.trim_initial_rest(lasa_data::INITIAL_REST_FRACTION)?,
        };
        let (set, transient) = set
            .trim_start_transients(&StartTransient::default())
            .context("trimming the start transients")?;
        let trimmed = rest.iter().zip(&transient).map(|(a, b)| a + b).collect();
        let source = match &set.source {
            DemoSource::Lasa(shape) => DataSource::Lasa {
                shape: shape.name().to_string(),
            },
            DemoSource::Files(paths) => DataSource::Files {
                names: paths.iter().map(|p| p.display().to_string()).collect(),
            },
        };
        let record = DataRecord {
            source,
            sha256: set.sha256.clone(),
            dim: set.dim,
            frame,
        };
        Ok(Self {
            set,
            record,
            trimmed,
        })
    }

    /// The LASA shape, if the data are one.
    pub fn shape(&self) -> Option<Shape> {
        match self.set.source {
            DemoSource::Lasa(s) => Some(s),
            DemoSource::Files(_) => None,
        }
    }

    /// A short name: the shape, or the files (`a.csv, b.csv` or `5 files in demos/`).
    pub fn label(&self) -> String {
        describe(&self.record.source)
    }

    /// The unit of the data: mm for LASA, else the frame's (`m`, `rad`, `m, rad`, `unit`).
    pub fn unit(&self) -> &'static str {
        match (&self.set.source, &self.record.frame) {
            (DemoSource::Lasa(_), _) => "mm",
            (_, Frame::Cartesian) => "m",
            (_, Frame::Joint) => "rad",
            (_, Frame::Pose { .. }) => "m, rad",
            (_, Frame::Task) => "unit",
        }
    }

    /// The data normalised for training ([`DemoSet::normalize`]) and the model file's record
    /// of the map: x = scale · x̃ + offset.
    ///
    /// # Errors
    /// Data that do not move.
    pub fn normalized(&self) -> Result<(NormalizedSet, Normalization)> {
        let n = self.set.normalize()?;
        let record = Normalization {
            scale: n.scale,
            offset: n.origin.clone(),
            unit: self.unit().into(),
        };
        Ok((n, record))
    }

    /// The demonstrations in a model's coordinates, x̃ = (x − offset)/scale by the model's own
    /// normalisation (the identity without one): for LASA data the very numbers training saw.
    ///
    /// # Errors
    /// A normalisation of another dimension.
    pub fn in_model_units(&self, normalization: Option<&Normalization>) -> Result<NormalizedSet> {
        let d = self.set.dim;
        let (scale, origin) = match normalization {
            Some(n) => (n.scale, n.offset.clone()),
            None => (1.0, vec![0.0; d]),
        };
        if origin.len() != d {
            bail!(
                "the model's normalisation has dimension {} but the data have dimension {d}",
                origin.len()
            );
        }
        let mut set = self.set.clone();
        for demo in &mut set.demos {
            for p in demo.pos.chunks_exact_mut(d) {
                for (x, o) in p.iter_mut().zip(&origin) {
                    *x = (*x - o) / scale;
                }
            }
            demo.vel.iter_mut().for_each(|v| *v /= scale);
        }
        Ok(NormalizedSet { set, scale, origin })
    }
}

/// A data source in a few words: the shape, or the files.
pub fn describe(source: &DataSource) -> String {
    match source {
        DataSource::Lasa { shape } => shape.clone(),
        DataSource::Files { names } if names.len() <= 3 => names.join(", "),
        DataSource::Files { names } => {
            let dir = Path::new(&names[0])
                .parent()
                .map(|p| p.display().to_string());
            match dir {
                Some(d) if !d.is_empty() => format!("{} files in {d}/", names.len()),
                _ => format!("{} files", names.len()),
            }
        }
    }
}

/// The frame of `files` by `choice`, checked against their columns, and their set (a pose
/// mapped to (p, r) about `orientation`, or about the mean end orientation if `None`).
fn files_to_set(
    files: &DemoFiles,
    choice: FrameChoice,
    orientation: Option<Quaternion>,
) -> Result<(DemoSet, Frame)> {
    let d = files.dim();
    let first = files.files[0].path.display();
    let layout = match choice {
        FrameChoice::Auto => files.layout(),
        FrameChoice::Task => Layout::Task,
        FrameChoice::Cartesian => Layout::Cartesian,
        FrameChoice::Joint => Layout::Joint,
        FrameChoice::Pose => Layout::Pose,
    };
    let need = match layout {
        Layout::Task => None,
        Layout::Cartesian => Some(3),
        Layout::Joint | Layout::Pose => Some(7),
    };
    if let Some(n) = need
        && n != d
    {
        bail!(
            "{first}: a {} demonstration has {n} coordinates after `t`, this one {d}",
            frame_name(layout)
        );
    }
    let frame = match layout {
        Layout::Task => Frame::Task,
        Layout::Cartesian => Frame::Cartesian,
        Layout::Joint => Frame::Joint,
        Layout::Pose => {
            files.check_quaternions()?;
            let q_star = match orientation {
                Some(q) => q,
                None => mean_end_orientation(files)?,
            };
            let set = pose_set(files, q_star)?;
            return Ok((
                set,
                Frame::Pose {
                    target_orientation: q_star,
                },
            ));
        }
    };
    let mut set = files.to_set();
    set.layout = layout;
    Ok((set, frame))
}

fn frame_name(layout: Layout) -> &'static str {
    match layout {
        Layout::Task => "task",
        Layout::Cartesian => "cartesian",
        Layout::Joint => "joint",
        Layout::Pose => "pose",
    }
}

/// The quaternion of row `k` of a pose file, normalised (checked unit within tolerance).
fn quaternion(row: &[f64]) -> Quaternion {
    let q = [row[3], row[4], row[5], row[6]];
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    q.map(|c| c / n)
}

/// The mean of the demonstrations' end orientations (the Karcher mean on SO(3)): q̄ ← q̄ ⊗
/// Exp(mean_i Log(q̄⁻¹ ⊗ q_i)), from the first end, until the mean rotation vector is below
/// 10⁻¹⁴ rad.
fn mean_end_orientation(files: &DemoFiles) -> Result<Quaternion> {
    let ends: Vec<Quaternion> = files
        .files
        .iter()
        .map(|f| quaternion(f.row(f.t.len() - 1)))
        .collect();
    let mut mean = ends[0];
    for _ in 0..100 {
        let frame = PoseFrame::new([0.0; 3], mean)?;
        let mut step = [0.0; 3];
        for (q, f) in ends.iter().zip(&files.files) {
            let r = frame.rotation_vector(*q).with_context(|| {
                format!(
                    "{}: its end orientation is half a turn from the other demonstrations'",
                    f.path.display()
                )
            })?;
            for i in 0..3 {
                step[i] += r[i] / ends.len() as f64;
            }
        }
        mean = pose::normalize(pose::multiply(mean, pose::exp(step)), "mean orientation")?;
        if step.iter().map(|c| c * c).sum::<f64>().sqrt() < 1e-14 {
            break;
        }
    }
    Ok(mean)
}

/// Pose files as the state s = (p, r), r = Log(q*⁻¹ ⊗ q) with every q flipped to q*'s
/// hemisphere.
fn pose_set(files: &DemoFiles, q_star: Quaternion) -> Result<DemoSet> {
    let frame = PoseFrame::new([0.0; 3], q_star)?;
    let columns = ["x", "y", "z", "rx", "ry", "rz"].map(String::from).to_vec();
    files.to_set_with(6, columns, Layout::Pose, |f| {
        let mut out = Vec::with_capacity(6 * f.t.len());
        for k in 0..f.t.len() {
            let row = f.row(k);
            let s = frame
                .to_state([row[0], row[1], row[2]], quaternion(row))
                .map_err(|e| {
                    anyhow::anyhow!(
                        "{}: the orientation is outside the log map's domain about the target \
                         orientation {q_star:?} ({e}); a pose demonstration must stay less than \
                         half a turn from its end orientation",
                        f.place(k)
                    )
                })?;
            out.extend_from_slice(&s);
        }
        Ok(out)
    })
}
