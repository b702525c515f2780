//! What the settings build: the network, the flow, the system and the optimiser's config.

use anyhow::{Context, Result};
use diffeo_ds::neural_field::{Architecture, Init, Network, NetworkSpec};
use diffeo_ds::{
    DiffeoDs, Flow, Integration, LatentDynamics, LrSchedule, Minibatch, Monitor, Precision,
    TrainConfig, TrajectoryLoss,
};

use super::{
    ArchitectureKind, MONITOR_POINTS_PER_DEMO, MonitorKind, PrecisionKind, Sampling, Schedule,
    TrainSettings,
};

impl TrainSettings {
    /// The network architecture: `network.architecture` with its `layers` and `width`.
    pub fn network_architecture(&self) -> Architecture {
        let (n, w) = (self.network.layers, self.network.width);
        match self.network.architecture {
            ArchitectureKind::Mlp => Architecture::Mlp {
                hidden_layers: n,
                width: w,
            },
            ArchitectureKind::Resnet => Architecture::ResNet {
                blocks: n,
                width: w,
            },
            ArchitectureKind::ResnetLn => Architecture::ResNetLn {
                blocks: n,
                width: w,
            },
        }
    }

    /// A freshly initialised flow of dimension `dim` with these settings.
    ///
    /// # Errors
    /// Invalid settings.
    pub fn build_flow(&self, target: &[f64]) -> Result<Flow> {
        let dim = target.len();
        let spec = NetworkSpec {
            architecture: self.network_architecture(),
            activation: self.network.activation,
            input_dim: dim,
            seed: self.seed,
            init: if self.network.zero_init {
                Init::ZeroField
            } else {
                Init::Default
            },
            spectral_norm: None,
            output_dim: None,
            time_input: true,
        };
        let net = Network::new(spec).context("building the network")?;
        let integration = Integration::Fixed {
            method: self.system.method,
            steps: self.system.steps,
        };
        if self.system.pinned {
            Flow::pinned(net, integration, target.to_vec())
        } else {
            Flow::new(net, integration)
        }
        .context("building the flow")
    }

    /// The system on the flow of [`TrainSettings::build_flow`] with K = `system.latent_gain` · I,
    /// and with a learned speed when `network.speed_layers > 0` (its output layer zero: s ≡ 1
    /// at the start).
    ///
    /// # Errors
    /// As [`TrainSettings::build_flow`]; a failed solve for y*.
    pub fn build_ds(&self, target: &[f64]) -> Result<DiffeoDs> {
        let flow = self.build_flow(target)?;
        let latent = LatentDynamics::isotropic(target.len(), self.system.latent_gain)?;
        let ds = DiffeoDs::new(flow, latent, target.to_vec())?;
        if self.network.speed_layers == 0 {
            return Ok(ds);
        }
        let sigma = diffeo_ds::speed_network(
            target.len(),
            self.network.speed_layers,
            self.network.speed_width,
            self.network.activation,
            self.seed,
        )?;
        Ok(ds.with_speed(sigma)?)
    }

    /// The optimiser settings of `diffeo_ds::train`.
    pub fn train_config(&self) -> TrainConfig {
        let (o, data, trajectory) = (&self.optimiser, &self.data, &self.trajectory);
        TrainConfig {
            iterations: o.iterations,
            budget_seconds: (o.budget_seconds > 0.0).then_some(o.budget_seconds),
            learning_rate: o.learning_rate,
            schedule: match o.schedule {
                Schedule::Constant => LrSchedule::Constant,
                Schedule::Cosine => LrSchedule::Cosine {
                    final_fraction: o.final_lr_fraction,
                },
            },
            minibatch: match (data.sampling, data.batch_size) {
                (Sampling::Stratified, _) => Minibatch::Stratified {
                    per_demo: data.points_per_demo,
                },
                (Sampling::Fixed, 0) => Minibatch::Full,
                (Sampling::Fixed, size) => Minibatch::Shuffled { size },
            },
            grad_clip: (o.grad_clip > 0.0).then_some(o.grad_clip),
            weight_decay: o.weight_decay,
            seed: self.seed,
            eval_every: self.monitor.eval_every,
            monitor: match self.monitor.criterion {
                MonitorKind::Rollout => Monitor::Rollout,
                MonitorKind::RolloutArea => Monitor::RolloutArea,
                MonitorKind::Solution => Monitor::Solution,
                MonitorKind::Loss => Monitor::Loss {
                    points_per_demo: Some(MONITOR_POINTS_PER_DEMO),
                },
            },
            threads: self.threads,
            trajectory: (trajectory.weight > 0.0).then_some(TrajectoryLoss {
                weight: trajectory.weight,
                points_per_demo: trajectory.points_per_demo,
                window: trajectory.window,
                path_weight: trajectory.path_weight,
            }),
            average: (o.average > 0.0).then_some(o.average),
            precision: match o.precision {
                PrecisionKind::F64 => Precision::F64,
                PrecisionKind::F32 => Precision::F32,
            },
            ..TrainConfig::default()
        }
    }
}
