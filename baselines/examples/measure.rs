//! Measures the figures quoted in `docs/baselines.md` and `docs/speed.md`: DMP fit time and
//! reproduction MSE on all 30 LASA shapes, and SDS-EF time per epoch at the release's architecture.
//!
//! `cargo run -p odemorph-baselines --example measure -- [sdsef-epochs]` (the dev profile is opt-level 3).

use std::time::Instant;

use baselines::{
    Demonstration, DmpConfig, MotionModel, OfficialPreprocessing, SdsEf, SdsEfConfig, fit_dmps,
    official_lasa_preprocessing, training_data,
};
use eval_metrics::{TrajectoryRef, mse};
use lasa_data::Shape;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let epochs: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(20);
    println!(
        "DMP (defaults), project normalisation, 1000 samples per demo, reproduction from each demo's start:"
    );
    println!(
        "{:<18} {:>12} {:>14} {:>14}",
        "shape", "fit ms", "mean MSE", "max end miss"
    );
    let mut all = Vec::new();
    for idx in 1..=30 {
        let shape = Shape::from_index(idx).ok_or("shape index")?;
        let norm = lasa_data::load(shape)?.normalize()?;
        let flat: Vec<(Vec<f64>, Vec<f64>, f64)> = norm
            .data
            .demos
            .iter()
            .map(|d| (d.pos_flat(), d.vel_flat(), d.dt))
            .collect();
        let demos: Vec<Demonstration<'_>> = flat
            .iter()
            .map(|(p, v, dt)| Demonstration::new(p, v, *dt))
            .collect();
        let t0 = Instant::now();
        let set = fit_dmps(&demos, 2, &DmpConfig::default())?;
        let fit_ms = t0.elapsed().as_secs_f64() * 1e3;
        let (mut total, mut miss) = (0.0, 0.0_f64);
        for (n, (p, _, dt)) in flat.iter().enumerate() {
            let r = set.dmps()[n].rollout(&p[..2], *dt, p.len() / 2 - 1)?;
            total += mse(TrajectoryRef::new(p, 2)?, TrajectoryRef::new(&r, 2)?)?;
            let k = r.len();
            miss = miss.max(((r[k - 2] - p[k - 2]).powi(2) + (r[k - 1] - p[k - 1]).powi(2)).sqrt());
        }
        let mean = total / flat.len() as f64;
        all.push(mean);
        println!(
            "{:<18} {:>12.2} {:>14.3e} {:>14.3e}",
            shape.name(),
            fit_ms,
            mean,
            miss
        );
    }
    println!(
        "mean over shapes: {:.3e}",
        all.iter().sum::<f64>() / all.len() as f64
    );

    for shape in [Shape::GShape, Shape::Sshape] {
        let data = lasa_data::load(shape)?;
        let flat: Vec<Vec<f64>> = data.demos.iter().map(|d| d.pos_flat()).collect();
        let refs: Vec<&[f64]> = flat.iter().map(|v| v.as_slice()).collect();
        let pre = official_lasa_preprocessing(
            &refs,
            2,
            data.demos[0].dt,
            &OfficialPreprocessing::default(),
        )?;
        let td = training_data(&pre.demonstrations(), 2)?;
        let cfg = SdsEfConfig {
            epochs,
            ..SdsEfConfig::default()
        };
        let mut model = SdsEf::new(2, pre.goal(), &cfg)?;
        let t0 = Instant::now();
        let report = model.train(&td, |_| std::ops::ControlFlow::Continue(()))?;
        let secs = t0.elapsed().as_secs_f64();
        println!(
            "SDS-EF {} (official preprocessing, {} samples, dt {}): {} epochs in {:.1} s ({:.3} s/epoch), loss {:.5} -> {:.5}",
            shape.name(),
            td.len(),
            pre.dt,
            report.history.len(),
            secs,
            secs / report.history.len() as f64,
            report.initial_loss,
            report.best_loss
        );
        let mut total = 0.0;
        for (p, _) in pre.positions.iter().zip(&pre.velocities) {
            let r = model.rollout(&p[..2], pre.dt, p.len() / 2 - 1)?;
            total += mse(TrajectoryRef::new(p, 2)?, TrajectoryRef::new(&r, 2)?)?;
        }
        println!(
            "  reproduction MSE (official-preprocessed units) {:.4e}",
            total / pre.positions.len() as f64
        );
    }
    Ok(())
}
