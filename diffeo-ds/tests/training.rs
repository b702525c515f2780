//! Training on a LASA shape lowers the loss by at least 10× and reproduces the demonstrations.
//!
//! CShape, MLP 2 × 32 tanh, RK4 × 10, 15 points per demonstration (105 pairs), 300 Adam steps.

use diffeo_ds::{
    DiffeoDs, Flow, JacobianMode, LatentDynamics, RolloutConfig, TrainConfig, TrainingData, train,
};
use lasa_data::Shape;

use crate::common::{mlp, rk4};

#[test]
fn training_on_cshape_lowers_the_loss_tenfold_and_reproduces_the_demos() {
    let shape = lasa_data::load(Shape::CShape)
        .unwrap()
        .normalize()
        .unwrap()
        .data;
    let sub = shape.subsample_to(15).unwrap();
    let (xs, vs) = sub.training_pairs_flat();
    let data = TrainingData::new(2, xs, vs).unwrap();
    let flow = Flow::new(mlp(2, 2, 32, 1), rk4(10)).unwrap();
    let mut ds = DiffeoDs::new(flow, LatentDynamics::identity(2), vec![0.0, 0.0]).unwrap();
    let config = TrainConfig {
        iterations: 300,
        learning_rate: 1e-2,
        ..TrainConfig::default()
    };
    let report = train(&mut ds, &data, None, &config, |_| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    println!(
        "CShape: loss {:.4e} -> {:.4e} ({:.1}x) in {} iterations, {:.1} s",
        report.initial_loss,
        report.final_loss,
        report.initial_loss / report.final_loss,
        report.iterations_run,
        report.seconds
    );
    assert!(
        report.final_loss * 10.0 <= report.initial_loss,
        "{report:?}"
    );

    // Reproduce every demonstration from its start with the demo's dt (Euler), and compare.
    let mut total = 0.0;
    for demo in &shape.demos {
        let cfg = RolloutConfig {
            mode: JacobianMode::Tangent,
            ..RolloutConfig::euler(demo.dt, demo.pos.len() - 1)
        };
        let path = ds.rollout(&demo.pos[0], &cfg).unwrap();
        let mse: f64 = demo
            .pos
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let s = path.state(i);
                (s[0] - p[0]).powi(2) + (s[1] - p[1]).powi(2)
            })
            .sum::<f64>()
            / demo.pos.len() as f64;
        total += mse;
    }
    let mse = total / shape.demos.len() as f64;
    println!("CShape reproduction MSE (normalised units²): {mse:.4e}");
    // Measured 1.3e-2 (normalised units², index-aligned as in the paper's eq. 14).
    assert!(mse < 3e-2, "reproduction MSE {mse:e}");
}
