//! The `lasa-bench` report: the trials ([`Trial`]) aggregated per protocol, shape and method
//! into the Markdown tables of `table.md`, the rows of `per_demo.csv` and the data of the box
//! plots. Every mean ± std is [`crate::stats::mean_std`] (population std).

use std::fmt::Write as _;

use lasa_data::Shape;

use crate::compare::{Job, MethodKind, Preprocessing, Protocol, Trial};
use crate::plot::{BoxChart, BoxFigure, BoxGroup};
use crate::stats::{mean_std, quartiles};
use learn::csv_table::CsvTable;
use learn::pipeline::DemoMetrics;

/// Reads one metric out of [`DemoMetrics`].
pub type Metric = fn(&DemoMetrics) -> f64;

/// The three reported metrics: name and accessor.
pub const METRICS: [(&str, Metric); 3] =
    [("MSE", |m| m.mse), ("SEA", |m| m.sea), ("DTW", |m| m.dtw)];

/// `m ± s` of `values`, or just `m` when there is a single value, or `—` when there is none
/// (the job failed or, in a report-only run, was not run; the closing notes list which).
pub fn cell(values: &[f64]) -> String {
    let (m, s) = mean_std(values);
    if values.is_empty() {
        "—".into()
    } else if values.len() > 1 {
        format!("{m:.2e} ± {s:.1e}")
    } else {
        format!("{m:.2e}")
    }
}

/// `s` with its first letter upper-case.
pub fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// The opening paragraph of `table.md`: units, trials and what a cell holds.
pub fn introduction(preprocessing: Preprocessing, trials: usize, seed: u64) -> String {
    format!(
        "Preprocessing `{}`; normalised units (MSE, SEA: units²; DTW: units). {} trial(s) per \
         shape from seed {}; settings in config.toml. Each cell: mean over the scored \
         demonstrations{}.\n",
        preprocessing.name(),
        trials,
        seed,
        if trials > 1 {
            ", then mean ± std over trials"
        } else {
            ""
        }
    )
}

/// The trials of `method` under `protocol`.
fn of(trials: &[Trial], protocol: Protocol, method: MethodKind) -> Vec<&Trial> {
    trials
        .iter()
        .filter(|t| t.protocol == protocol && t.method == method)
        .collect()
}

/// The std over seeds of the mean of `f` over all `shapes` shapes, counting only the seeds
/// with a trial on every shape; `None` with fewer than two such seeds.
fn seed_spread(trials: &[&Trial], shapes: usize, f: Metric) -> Option<f64> {
    let mut seeds: Vec<u64> = trials.iter().map(|t| t.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let means: Vec<f64> = seeds
        .iter()
        .map(|&seed| {
            trials
                .iter()
                .filter(|t| t.seed == seed)
                .map(|t| f(&t.run.mean))
                .collect::<Vec<f64>>()
        })
        .filter(|v| v.len() == shapes)
        .map(|v| mean_std(&v).0)
        .collect();
    (means.len() > 1).then(|| mean_std(&means).1)
}

/// The Markdown section of one protocol: `f` per shape and overall for every method, the ODE
/// method's relative change against each baseline, and the fit times.
pub fn protocol_table(
    protocol: Protocol,
    shapes: &[Shape],
    methods: &[MethodKind],
    trials: &[Trial],
) -> String {
    let section = Section {
        protocol,
        shapes,
        methods,
        trials,
    };
    let mut md = section.header();
    md.push_str(&section.shape_rows());
    md.push_str(&section.all_shapes_row());
    if methods.contains(&MethodKind::Ode) && methods.len() > 1 {
        md.push_str(&section.ode_vs_baselines());
    }
    md.push_str(&section.fit_times());
    md
}

/// What one protocol's section of `table.md` is written from ([`protocol_table`]).
struct Section<'a> {
    protocol: Protocol,
    shapes: &'a [Shape],
    methods: &'a [MethodKind],
    trials: &'a [Trial],
}

impl Section<'_> {
    /// The trials of `method` under this protocol.
    fn of(&self, method: MethodKind) -> Vec<&Trial> {
        of(self.trials, self.protocol, method)
    }

    /// `f` of the mean of every trial of `method` on `shape`, one value per seed.
    fn shape_mean(&self, method: MethodKind, shape: Shape, f: Metric) -> Vec<f64> {
        self.of(method)
            .iter()
            .filter(|t| t.shape == shape.name())
            .map(|t| f(&t.run.mean))
            .collect()
    }

    /// Each shape's mean over its seeds of `f` of `method`, for the shapes `among` that it ran.
    fn per_shape(&self, method: MethodKind, among: &[Shape], f: Metric) -> Vec<f64> {
        among
            .iter()
            .map(|&s| self.shape_mean(method, s, f))
            .filter(|v| !v.is_empty())
            .map(|v| mean_std(&v).0)
            .collect()
    }

    /// The section's title, its description and the table's header lines.
    fn header(&self) -> String {
        let mut md = format!(
            "\n## {} protocol\n\n{}.\n\n| shape |",
            capitalise(self.protocol.name()),
            self.protocol.description()
        );
        for (metric, _) in METRICS {
            for m in self.methods {
                let _ = write!(md, " {metric} {} |", m.label());
            }
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(METRICS.len() * self.methods.len()));
        md.push('\n');
        md
    }

    /// One row per shape: every metric of every method over the seeds.
    fn shape_rows(&self) -> String {
        let mut md = String::new();
        for &shape in self.shapes {
            let _ = write!(md, "| {} |", shape.name());
            for (_, f) in METRICS {
                for &m in self.methods {
                    let _ = write!(md, " {} |", cell(&self.shape_mean(m, shape, f)));
                }
            }
            md.push('\n');
        }
        md
    }

    /// The overall row and its note: each shape's mean over its seeds, then the mean ± std of
    /// those over the shapes; with several seeds, also the std over seeds of the all-shape mean.
    fn all_shapes_row(&self) -> String {
        let mut md = format!("| **all {} shapes** |", self.shapes.len());
        for (_, f) in METRICS {
            for &m in self.methods {
                let (mean, std) = mean_std(&self.per_shape(m, self.shapes, f));
                let _ = write!(md, " **{mean:.2e}** ± {std:.1e}");
                if let Some(spread) = seed_spread(&self.of(m), self.shapes.len(), f) {
                    let _ = write!(md, " (seeds ± {spread:.1e})");
                }
                md.push_str(" |");
            }
        }
        md.push_str(
            "\n\nThe last row: the mean over the shapes of each shape's mean over its seeds, ± \
             the std over the shapes; with several seeds, in brackets, the std over the seeds \
             of the all-shape mean (seeds that completed every shape).\n\n",
        );
        md
    }

    /// The "ODE vs" table: its explanation, header and one row per baseline.
    fn ode_vs_baselines(&self) -> String {
        let mut md = String::from(
            "Relative change of the ODE method's overall mean against each baseline, \
             (ODE − baseline) / baseline, over the shapes both completed, each shape's mean \
             taken over its seeds (negative: ODE lower, i.e. better), on how many of those \
             shapes the ODE method's mean is the lower one, and the median over those shapes of \
             the ratio ODE / baseline (robust to a few shapes where one method fails):\n\n\
             | ODE vs |",
        );
        for (name, _) in METRICS {
            let _ = write!(md, " {name} |");
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(METRICS.len()));
        md.push('\n');
        for &b in self.methods.iter().filter(|&&m| m != MethodKind::Ode) {
            md.push_str(&self.ode_vs_row(b));
        }
        md.push('\n');
        md
    }

    /// The row of `baseline` in the "ODE vs" table, over the shapes both methods ran: per
    /// metric the relative change of the means, the shapes where ODE is lower and the median
    /// ratio.
    fn ode_vs_row(&self, baseline: MethodKind) -> String {
        let mut md = format!("| {} |", baseline.label());
        let ran = |m: MethodKind, s: Shape| self.of(m).iter().any(|t| t.shape == s.name());
        let both: Vec<Shape> = self
            .shapes
            .iter()
            .copied()
            .filter(|&s| ran(MethodKind::Ode, s) && ran(baseline, s))
            .collect();
        for (_, f) in METRICS {
            let ours = self.per_shape(MethodKind::Ode, &both, f);
            let theirs = self.per_shape(baseline, &both, f);
            let wins = ours.iter().zip(&theirs).filter(|(o, t)| o < t).count();
            let (o, t) = (mean_std(&ours).0, mean_std(&theirs).0);
            let ratios: Vec<f64> = ours.iter().zip(&theirs).map(|(o, t)| o / t).collect();
            let median = quartiles(&ratios).map_or(f64::NAN, |q| q[2]);
            let _ = write!(
                md,
                " {:+.1} % (lower on {wins}/{}; median ratio {median:.2}) |",
                100.0 * (o - t) / t,
                both.len()
            );
        }
        md.push('\n');
        md
    }

    /// The line of fit times: mean ± std and total per method.
    fn fit_times(&self) -> String {
        let mut md =
            String::from("Fit time per shape and trial (training only, rollouts excluded):");
        for &m in self.methods {
            let secs: Vec<f64> = self.of(m).iter().map(|t| t.run.fit_seconds).collect();
            let (mean, std) = mean_std(&secs);
            let total: f64 = secs.iter().sum();
            let _ = write!(
                md,
                " {} {mean:.3} ± {std:.3} s over {} trials (total {total:.0} s);",
                m.label(),
                secs.len()
            );
        }
        md.pop();
        md.push_str(".\n");
        md
    }
}

/// The missing jobs grouped by protocol, method and seed, in order of first appearance:
/// `reproduction SDS-EF (shortened) seed 1: all 30 shapes; generalisation … seed 0: BendedLine`
/// (`shapes` is the number of shapes the run asked for).
fn missing_summary(missing: &[Job], shapes: usize) -> String {
    let mut groups: Vec<((Protocol, MethodKind, u64), Vec<Shape>)> = Vec::new();
    for m in missing {
        let key = (m.protocol, m.method, m.seed);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, g)) => g.push(m.shape),
            None => groups.push((key, vec![m.shape])),
        }
    }
    groups
        .iter()
        .map(|((protocol, method, seed), g)| {
            let which = if g.len() == shapes && shapes > 1 {
                format!("all {shapes} shapes")
            } else {
                g.iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")
            };
            format!(
                "{} {} seed {seed}: {which}",
                protocol.name(),
                method.label()
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The closing notes of `table.md`: trainings stopped on a non-finite loss, the failed jobs
/// (`failures`, already formatted), the jobs of a report-only run that have no saved trial
/// (`missing`, out of `shapes` shapes) and the wall-clock time `wall` in seconds (`None` for a
/// report-only run).
pub fn closing_notes(
    trials: &[Trial],
    failures: &[String],
    missing: &[Job],
    shapes: usize,
    wall: Option<f64>,
) -> String {
    let mut md = String::new();
    let stops: Vec<String> = trials
        .iter()
        .filter_map(|t| {
            t.run.nonfinite_at.map(|k| {
                format!(
                    "{} {} {} seed {} (step {k})",
                    t.protocol.name(),
                    t.method.label(),
                    t.shape,
                    t.seed
                )
            })
        })
        .collect();
    if !stops.is_empty() {
        let _ = writeln!(
            md,
            "\nTraining stopped on a non-finite loss, lowest-loss parameters kept: {}.",
            stops.join("; ")
        );
    }
    if !failures.is_empty() {
        let _ = writeln!(
            md,
            "\nFailed jobs (left out of every table): {}.",
            failures.join("; ")
        );
    }
    if !missing.is_empty() {
        let _ = writeln!(
            md,
            "\nNo saved trial (the job failed when it ran, or has not run yet), left out of every table: {} jobs: {}.",
            missing.len(),
            missing_summary(missing, shapes)
        );
    }
    let _ = match wall {
        Some(w) => writeln!(md, "\nWall-clock time of the whole benchmark: {w:.0} s."),
        None => writeln!(
            md,
            "\nWritten from the saved trials (`--report-only`), training nothing."
        ),
    };
    md
}

/// `per_demo.csv`: one row per scored demonstration of every trial.
pub fn per_demo_csv(trials: &[Trial]) -> CsvTable {
    let mut csv = CsvTable::new(&[
        "protocol",
        "method",
        "shape",
        "seed",
        "demo",
        "mse",
        "sea",
        "dtw",
        "endpoint_error",
        "fit_seconds",
        "final_loss",
    ]);
    for t in trials {
        for (&k, m) in t.run.eval_demos.iter().zip(&t.run.per_demo) {
            csv.push(vec![
                t.protocol.name().into(),
                t.method.name().into(),
                t.shape.clone(),
                t.seed.to_string(),
                k.to_string(),
                format!("{:e}", m.mse),
                format!("{:e}", m.sea),
                format!("{:e}", m.dtw),
                format!("{:e}", m.endpoint_error),
                format!("{:.3}", t.run.fit_seconds),
                t.run.final_loss.map_or(String::new(), |l| format!("{l:e}")),
            ]);
        }
    }
    csv
}

/// One box per method: `f` of every scored demonstration over all shapes and seeds.
fn method_groups(
    trials: &[Trial],
    protocol: Protocol,
    methods: &[MethodKind],
    f: Metric,
) -> Vec<BoxGroup> {
    methods
        .iter()
        .map(|&m| BoxGroup {
            label: m.label().into(),
            values: of(trials, protocol, m)
                .iter()
                .flat_map(|t| t.run.per_demo.iter().map(f))
                .collect(),
        })
        .collect()
}

/// The Fig. 6-style box plots of one protocol: MSE above, SEA below, a box per method.
pub fn box_figure(protocol: Protocol, methods: &[MethodKind], trials: &[Trial]) -> BoxFigure {
    let name = capitalise(protocol.name());
    BoxFigure(vec![
        BoxChart {
            title: format!("LASA {name}: MSE per demonstration (all shapes and seeds)"),
            y_desc: "MSE (normalised units²)".into(),
            groups: method_groups(trials, protocol, methods, |m| m.mse),
        },
        BoxChart {
            title: format!("LASA {name}: swept error area per demonstration"),
            y_desc: "SEA (normalised units²)".into(),
            groups: method_groups(trials, protocol, methods, |m| m.sea),
        },
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare::MethodRun;

    #[test]
    fn missing_jobs_are_grouped_by_protocol_method_and_seed() {
        let job = |protocol, method, shape, seed| Job {
            protocol,
            method,
            shape,
            seed,
        };
        let (r, g) = (Protocol::Reproduction, Protocol::Generalisation);
        let missing = [
            job(r, MethodKind::SdsEf, Shape::Angle, 1),
            job(r, MethodKind::SdsEf, Shape::Sshape, 1),
            job(g, MethodKind::Dmp, Shape::Sshape, 0),
        ];
        assert_eq!(
            missing_summary(&missing, 2),
            "reproduction SDS-EF seed 1: all 2 shapes; generalisation DMP seed 0: Sshape"
        );
        assert_eq!(
            missing_summary(&missing[..1], 2),
            "reproduction SDS-EF seed 1: Angle"
        );
    }

    fn metrics(v: f64) -> DemoMetrics {
        DemoMetrics {
            mse: v,
            sea: 2.0 * v,
            dtw: 3.0 * v,
            endpoint_error: 0.0,
        }
    }

    fn trial(method: MethodKind, seed: u64, per_demo: &[f64]) -> Trial {
        let per: Vec<DemoMetrics> = per_demo.iter().map(|&v| metrics(v)).collect();
        let mean = per_demo.iter().sum::<f64>() / per_demo.len() as f64;
        Trial {
            protocol: Protocol::Reproduction,
            method,
            shape: Shape::Line.name().into(),
            seed,
            key: String::new(),
            run: MethodRun {
                eval_demos: (0..per.len()).collect(),
                per_demo: per,
                mean: metrics(mean),
                fit_seconds: 1.5,
                final_loss: None,
                nonfinite_at: None,
                restarts: 0,
                monitor_history: Vec::new(),
                repros: Vec::new(),
                model: None,
            },
        }
    }

    #[test]
    fn cells_show_mean_and_population_std() {
        assert_eq!(cell(&[]), "—");
        assert_eq!(cell(&[0.25]), "2.50e-1");
        // Mean 2, population std 1 (the sample std would be √2).
        assert_eq!(cell(&[1.0, 3.0]), "2.00e0 ± 1.0e0");
        assert_eq!(capitalise("generalisation"), "Generalisation");
        assert_eq!(capitalise(""), "");
    }

    /// Two seeds each: the ODE method's means are 1 and 3 (MSE), the DMP's 4 and 4, so the
    /// overall cells are 2 ± 1 and 4 ± 0, and the ODE method is 50 % lower on the one shape.
    #[test]
    fn the_protocol_table_aggregates_over_seeds() {
        let trials = [
            trial(MethodKind::Ode, 0, &[1.0]),
            trial(MethodKind::Ode, 1, &[2.0, 4.0]),
            trial(MethodKind::Dmp, 0, &[4.0]),
            trial(MethodKind::Dmp, 1, &[4.0]),
        ];
        let methods = [MethodKind::Ode, MethodKind::Dmp];
        let md = protocol_table(Protocol::Reproduction, &[Shape::Line], &methods, &trials);
        assert!(md.starts_with("\n## Reproduction protocol\n"), "{md}");
        assert!(
            md.contains("| Line | 2.00e0 ± 1.0e0 | 4.00e0 ± 0.0e0 | 4.00e0 ± 2.0e0 |"),
            "{md}"
        );
        // One shape: no spread over shapes; the two seeds' all-shape means are 1 and 3.
        assert!(
            md.contains("| **all 1 shapes** | **2.00e0** ± 0.0e0 (seeds ± 1.0e0) |"),
            "{md}"
        );
        assert!(
            md.contains("| DMP | -50.0 % (lower on 1/1; median ratio 0.50) | -50.0 % (lower on 1/1; median ratio 0.50) |"),
            "{md}"
        );
        assert!(
            md.ends_with(" DMP 1.500 ± 0.000 s over 2 trials (total 3 s).\n"),
            "{md}"
        );
        let csv = per_demo_csv(&trials).to_text().unwrap();
        assert_eq!(csv.lines().count(), 1 + 5);
        let fig = box_figure(Protocol::Reproduction, &methods, &trials);
        assert_eq!(fig.0[0].groups[0].values, [1.0, 2.0, 4.0]);
        assert_eq!(fig.0[1].groups[1].values, [8.0, 8.0]);
    }

    /// Seeds per shape may differ between methods (three ODE seeds against one of a baseline,
    /// or a shape whose run failed): the comparison is between each shape's mean over its
    /// seeds. ODE: Line seeds 1 and 3 (mean 2), Sine 5; DMP: Line 4, Sine 10.
    #[test]
    fn methods_with_different_seed_counts_are_compared_by_their_shape_means() {
        let mut sine_ode = trial(MethodKind::Ode, 0, &[5.0]);
        let mut sine_dmp = trial(MethodKind::Dmp, 0, &[10.0]);
        sine_ode.shape = Shape::Sine.name().into();
        sine_dmp.shape = Shape::Sine.name().into();
        let trials = [
            trial(MethodKind::Ode, 0, &[1.0]),
            trial(MethodKind::Ode, 1, &[3.0]),
            sine_ode,
            trial(MethodKind::Dmp, 0, &[4.0]),
            sine_dmp,
        ];
        let methods = [MethodKind::Ode, MethodKind::Dmp];
        let shapes = [Shape::Line, Shape::Sine];
        let md = protocol_table(Protocol::Reproduction, &shapes, &methods, &trials);
        // Shape means 2 and 5: 3.5 ± 1.5; only seed 0 has both shapes, so no seed spread.
        assert!(
            md.contains("| **all 2 shapes** | **3.50e0** ± 1.5e0 | **7.00e0** ± 3.0e0 |"),
            "{md}"
        );
        // (3.5 − 7) / 7, lower on both shapes, each shape at half the baseline.
        assert!(
            md.contains("| DMP | -50.0 % (lower on 2/2; median ratio 0.50) |"),
            "{md}"
        );
    }
}
