//! Train the diffeomorphic DS on one LASA shape and report the loss and reproduction MSE.
//!
//! `cargo run --release -p odemorph-diffeo-ds --example train_lasa -- [SHAPE] [ITERS] [LAYERS] [WIDTH] [LR] [POINTS_PER_DEMO] [STEPS]`
//! (`THREADS=n` sets the gradient threads, `TRACE=1` prints the rollouts against the demos).

use std::ops::ControlFlow;

use diffeo_ds::neural_field::{Activation, Network, NetworkSpec};
use diffeo_ds::ode_solvers::Method;
use diffeo_ds::{
    DiffeoDs, Flow, Integration, LatentDynamics, RolloutConfig, TrainConfig, TrainingData, train,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_string());
    let shape: lasa_data::Shape = arg(0, "Sshape").parse()?;
    let iterations: usize = arg(1, "300").parse()?;
    let layers: usize = arg(2, "2").parse()?;
    let width: usize = arg(3, "32").parse()?;
    let lr: f64 = arg(4, "1e-2").parse()?;
    let points: usize = arg(5, "25").parse()?;
    let steps: usize = arg(6, "10").parse()?;

    let data = lasa_data::load(shape)?.normalize()?.data;
    let (xs, vs) = data.subsample_to(points)?.training_pairs_flat();
    let pairs = TrainingData::new(2, xs, vs)?;
    let net = Network::new(NetworkSpec::mlp(2, layers, width, Activation::Tanh))?;
    let flow = Flow::new(
        net,
        Integration::Fixed {
            method: Method::Rk4,
            steps,
        },
    )?;
    let mut ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0])?;
    let config = TrainConfig {
        iterations,
        learning_rate: lr,
        ..TrainConfig::default()
    };
    let report = train(&mut ds, &pairs, None, &config, |p| {
        if p.iteration % 100 == 0 {
            eprintln!(
                "iter {:5} loss {:.4e} best {:.4e} {:.1}s",
                p.iteration,
                p.loss,
                p.best_loss,
                p.elapsed.as_secs_f64()
            );
        }
        ControlFlow::Continue(())
    })?;
    let mean_sq_speed = pairs.velocities().iter().map(|v| v * v).sum::<f64>() / pairs.len() as f64;
    eprintln!("mean squared demo speed {mean_sq_speed:.4e}");
    let mut total = 0.0;
    for demo in &data.demos {
        if std::env::var("TRACE").is_ok() {
            let path = ds.rollout(
                &demo.pos[0],
                &RolloutConfig::euler(demo.dt, demo.pos.len() - 1),
            )?;
            for i in (0..demo.pos.len()).step_by(100) {
                eprintln!(
                    "  {i:4} demo ({:+.3}, {:+.3}) model ({:+.3}, {:+.3})",
                    demo.pos[i][0],
                    demo.pos[i][1],
                    path.state(i)[0],
                    path.state(i)[1]
                );
            }
        }
        let path = ds.rollout(
            &demo.pos[0],
            &RolloutConfig::euler(demo.dt, demo.pos.len() - 1),
        )?;
        total += demo
            .pos
            .iter()
            .enumerate()
            .map(|(i, p)| (path.state(i)[0] - p[0]).powi(2) + (path.state(i)[1] - p[1]).powi(2))
            .sum::<f64>()
            / demo.pos.len() as f64;
    }
    println!(
        "{} iters {iterations} net {layers}x{width} lr {lr} points/demo {points}: loss {:.4e} -> {:.4e} ({:.1}x), MSE {:.4e}, {:.1} s",
        shape.name(),
        report.initial_loss,
        report.final_loss,
        report.initial_loss / report.final_loss,
        total / data.demos.len() as f64,
        report.seconds
    );
    // Peak resident memory of the whole process (Linux).
    if let Ok(status) = std::fs::read_to_string("/proc/self/status")
        && let Some(line) = status.lines().find(|l| l.starts_with("VmHWM"))
    {
        println!("peak memory: {}", line.trim_start_matches("VmHWM:").trim());
    }
    Ok(())
}
