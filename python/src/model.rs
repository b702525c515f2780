//! `odemorph.DiffeoDS`: training, batch queries and the model file.

use std::ops::ControlFlow;
use std::path::PathBuf;

use diffeo_ds::{
    JacobianMode, Normalization, Precision, Progress, RolloutConfig, SavedModel, TimeStepper,
    TrainReport, TrainingData,
};
use learn::pipeline;
use learn::progress::Bar;
use learn::settings::{Origin, Overrides, TrainSettings};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use crate::arrays::{Points, float_array, matrix, view2};
use crate::errors;

/// A learned, globally asymptotically stable dynamical system ẋ = f(x) with equilibrium x*:
/// f(x) = J_1(y) f0(y), y = φ_1⁻¹(x), for an ODE-driven diffeomorphism φ_1 and the latent
/// system f0(y) = −K (y − y*).
///
/// Train one with `DiffeoDS.fit`, or read a model file (the CLI's `model.json`) with
/// `DiffeoDS.load`.
#[pyclass(name = "DiffeoDS", module = "odemorph", frozen)]
pub struct PyDiffeoDs {
    model: SavedModel,
    report: Option<TrainReport>,
}

/// The training observer's state: the bar or callback, and an error to re-raise.
struct Watch {
    /// Attempts the run trains (the bar shows which one a step is from).
    attempts: usize,
    bar: Option<Bar>,
    callback: Option<Py<PyAny>>,
    error: Option<PyErr>,
}

impl Watch {
    /// Draws progress, calls the callback and checks for Ctrl-C, all between two steps.
    fn observe(&mut self, attempt: usize, p: &Progress) -> ControlFlow<()> {
        if let Some(bar) = &mut self.bar {
            // The bar's own Ctrl-C flag is never set here: Python owns SIGINT.
            let _ = bar.observe_attempt(attempt, self.attempts, p);
        }
        Python::attach(|py| {
            if let Err(e) = py.check_signals() {
                return self.stop(py, e);
            }
            let Some(callback) = &self.callback else {
                return ControlFlow::Continue(());
            };
            match progress_dict(py, attempt, p).and_then(|d| callback.call1(py, (d,))) {
                Ok(r)
                    if r.bind(py).is_instance_of::<PyBool>()
                        && !r.is_truthy(py).unwrap_or(true) =>
                {
                    ControlFlow::Break(())
                }
                Ok(_) => ControlFlow::Continue(()),
                Err(e) => self.stop(py, e),
            }
        })
    }

    /// Ends training on a Python error: Ctrl-C, between two steps or inside the callback, keeps
    /// the best model; any other error is kept to re-raise.
    fn stop(&mut self, py: Python<'_>, e: PyErr) -> ControlFlow<()> {
        if !e.is_instance_of::<PyKeyboardInterrupt>(py) {
            self.error = Some(e);
        }
        ControlFlow::Break(())
    }
}

/// The observer's view of one step as a dict.
fn progress_dict<'py>(
    py: Python<'py>,
    attempt: usize,
    p: &Progress,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("attempt", attempt)?;
    d.set_item("iteration", p.iteration)?;
    d.set_item("iterations", p.iterations)?;
    d.set_item("loss", p.loss)?;
    d.set_item("best_loss", p.best_loss)?;
    d.set_item("learning_rate", p.learning_rate)?;
    d.set_item("elapsed", p.elapsed.as_secs_f64())?;
    Ok(d)
}

/// A Python setting value as JSON (bool, int, float or str).
fn setting_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(serde_json::Value::Bool(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return match v.extract::<i64>() {
            Ok(i) => Ok(i.into()),
            Err(_) => Err(PyValueError::new_err(format!(
                "setting {key}: {v} is out of range"
            ))),
        };
    }
    if v.is_instance_of::<PyFloat>() {
        let f: f64 = v.extract()?;
        return serde_json::Number::from_f64(f)
            .map(serde_json::Value::Number)
            .ok_or_else(|| PyValueError::new_err(format!("setting {key}: {f} is not finite")));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(serde_json::Value::String(v.extract()?));
    }
    Err(PyValueError::new_err(format!(
        "setting {key}: expected a bool, int, float or str, got {}",
        v.get_type().name()?
    )))
}

/// The sampling interval of each of `n` demonstrations: one float for all, or one each.
fn intervals(dt: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Vec<Option<f64>>> {
    let Some(dt) = dt else {
        return Ok(vec![None; n]);
    };
    if let Ok(one) = dt.extract::<f64>() {
        return Ok(vec![Some(one); n]);
    }
    let each: Vec<f64> = dt.extract().map_err(|_| {
        PyValueError::new_err("dt: expected a float or one float per demonstration")
    })?;
    if each.len() != n {
        return Err(PyValueError::new_err(format!(
            "dt: {} values for {n} demonstrations",
            each.len()
        )));
    }
    Ok(each.into_iter().map(Some).collect())
}

/// A normalisation record from `{"scale": float, "offset": [...], "unit": str}`.
fn parse_normalization(d: &Bound<'_, PyDict>, dim: usize) -> PyResult<Normalization> {
    let get = |k: &str| {
        d.get_item(k)?
            .ok_or_else(|| PyValueError::new_err(format!("normalization: missing key {k:?}")))
    };
    let n = Normalization {
        scale: get("scale")?.extract()?,
        offset: get("offset")?.extract()?,
        unit: match d.get_item("unit")? {
            Some(u) => u.extract()?,
            None => String::new(),
        },
    };
    if !(n.scale.is_finite() && n.scale > 0.0)
        || n.offset.len() != dim
        || !n.offset.iter().all(|v| v.is_finite())
    {
        return Err(PyValueError::new_err(format!(
            "normalization needs a positive scale and a finite offset of length {dim}"
        )));
    }
    Ok(n)
}

/// The time stepper named `method`.
fn stepper(method: &str) -> PyResult<TimeStepper> {
    match method {
        "euler" => Ok(TimeStepper::Euler),
        "rk4" => Ok(TimeStepper::Rk4),
        other => Err(PyValueError::new_err(format!(
            "method: `{other}` is not a time stepper; valid: euler, rk4"
        ))),
    }
}

fn mode(name: &str) -> PyResult<JacobianMode> {
    name.parse().map_err(errors::ds)
}

#[pymethods]
impl PyDiffeoDs {
    /// Trains a system on demonstrations.
    ///
    /// `positions` and `velocities` are lists with one T × d array per demonstration (all of
    /// one dimension d). `dt` is the sampling interval (one float, or one per demonstration);
    /// without it the demonstrations cannot be rolled out, so the `loss` monitor is used, the
    /// trajectory term is off (`trajectory_weight=0`) and one seed is trained (`attempts=1`)
    /// unless these keys are given. Data that are not 2-D compare attempts by rollout MSE
    /// (`select_by="rollout"`; the swept area is 2-D) unless the key is given. `target` is the equilibrium x*
    /// (default: the mean of the demonstrations' last positions). `normalization` is stored
    /// in the model file (`Demonstrations.normalization` for LASA shapes).
    ///
    /// `progress`: `None` or `True` (default) draws a bar on a terminal's stderr, `False` draws none,
    /// a callable is called after every step with a dict (`attempt`, `iteration`, `iterations`,
    /// `loss`, `best_loss`, `learning_rate`, `elapsed`) and stops training by returning `False`.
    /// With several attempts and threads (the defaults: three and two), attempts train side by
    /// side, so steps of two attempts interleave (`attempt` 0 = the first seed); a `False`
    /// stops them all. The kept model does not depend on `threads` then.
    ///
    /// `**settings` are the settings of the CLI's `config.toml` by their flat names
    /// (`iterations`, `learning_rate`, `layers`, `width`, `method`, `steps`, ...) or their
    /// dotted keys (`**{"optimiser.learning_rate": 1e-3}`), each once; an unknown one is a
    /// `ValueError` listing the valid ones. `seed` seeds the initialisation and the
    /// minibatches. The GIL is released while training; Ctrl-C stops after the current step
    /// and returns the best parameters seen (`report["termination"] == "interrupted"`).
    #[staticmethod]
    ///
    /// `data`: the `odemorph.demos.Demonstrations` the arrays are (`demos.load(path)`); the
    /// model then records them as the CLI's `train --demos` does (source, sha256, dimension,
    /// frame), and their normalisation and target are used unless given. The arrays must be
    /// exactly its `positions` and `velocities`.
    #[pyo3(signature = (positions, velocities, *, dt = None, target = None, seed = 0, normalization = None, progress = None, data = None, **settings))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        py: Python<'_>,
        positions: Vec<Bound<'_, PyAny>>,
        velocities: Vec<Bound<'_, PyAny>>,
        dt: Option<Bound<'_, PyAny>>,
        target: Option<Bound<'_, PyAny>>,
        seed: u64,
        normalization: Option<Bound<'_, PyDict>>,
        progress: Option<Bound<'_, PyAny>>,
        data: Option<PyRef<'_, crate::demos::Demonstrations>>,
        settings: Option<Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        if positions.len() != velocities.len() {
            return Err(PyValueError::new_err(format!(
                "{} position arrays but {} velocity arrays",
                positions.len(),
                velocities.len()
            )));
        }
        if positions.is_empty() {
            return Err(PyValueError::new_err("no demonstrations"));
        }
        // The keywords are settings by key, dotted or flat, as in a config.toml.
        let mut overrides = Overrides::default();
        if let Some(s) = &settings {
            for (k, v) in s.iter() {
                let key: String = k.extract()?;
                let value = setting_value(&key, &v)?;
                overrides
                    .set(&key, value, Origin::Keyword)
                    .map_err(errors::pipeline)?;
            }
        }
        overrides
            .set("seed", seed, Origin::Keyword)
            .map_err(errors::pipeline)?;
        let dts = intervals(dt.as_ref(), positions.len())?;
        let mut defaults: Vec<(&str, serde_json::Value)> = Vec::new();
        if dts.iter().any(Option::is_none) {
            defaults.push(("monitor.criterion", "loss".into()));
            defaults.push(("trajectory.weight", 0.0.into()));
            defaults.push(("attempts.count", 1.into()));
        }
        let (mut ps, mut vs) = (Vec::new(), Vec::new());
        for (i, (p, v)) in positions.iter().zip(&velocities).enumerate() {
            ps.push(matrix(p, &format!("positions[{i}]"))?);
            vs.push(matrix(v, &format!("velocities[{i}]"))?);
        }
        // The swept area that compares attempts by default is defined in 2-D only.
        if view2(&ps[0]).ncols() != 2 {
            defaults.push(("attempts.select_by", "rollout".into()));
        }
        for (key, value) in defaults {
            overrides
                .set_unless_given(key, value)
                .map_err(errors::pipeline)?;
        }
        let settings = TrainSettings::default()
            .overridden(&overrides)
            .map_err(errors::pipeline)?;
        let demos: Vec<_> = ps
            .iter()
            .zip(&vs)
            .zip(&dts)
            .map(|((p, v), dt)| (view2(p), view2(v), *dt))
            .collect();
        let full = TrainingData::from_arrays(&demos).map_err(|e| errors::ds(e.into()))?;
        if let Some(demos) = &data {
            demos.check_arrays(&ps, &vs)?;
        }
        let target = match (&target, &data) {
            (Some(t), _) => float_array(t, "target", &[1])?.as_slice()?.to_vec(),
            (None, Some(demos)) => vec![0.0; demos.dim],
            (None, None) => full.mean_endpoint(),
        };
        let normalization = match (normalization, &data) {
            (Some(n), _) => Some(parse_normalization(&n, full.dim())?),
            (None, Some(demos)) => Some(demos.normalization.clone()),
            (None, None) => None,
        };
        let record = data.as_ref().map(|demos| demos.record.clone());
        let mut watch = Watch {
            attempts: settings.attempts.count,
            bar: None,
            callback: None,
            error: None,
        };
        match progress {
            Some(p) if p.is_callable() => watch.callback = Some(p.unbind()),
            Some(p) if !p.is_truthy()? => {}
            _ => watch.bar = Some(Bar::new("fit")),
        }
        let trained = py.detach(|| {
            let sets = pipeline::training_sets_of(full, &settings)?;
            let out = pipeline::train_ds(&sets, &target, &settings, |attempt, p| {
                watch.observe(attempt, p)
            });
            if let Some(bar) = &watch.bar {
                bar.finish();
            }
            out
        });
        if let Some(e) = watch.error {
            return Err(e);
        }
        let (ds, report) = trained.map_err(errors::pipeline)?;
        Ok(Self {
            model: SavedModel {
                ds,
                normalization,
                data: record,
            },
            report: Some(report),
        })
    }

    /// Reads a model file (the CLI's `model.json`). Raises `OSError` if it cannot be read and
    /// `ValueError` if it is not a valid model.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let model = py.detach(|| SavedModel::load(&path)).map_err(errors::ds)?;
        Ok(Self {
            model,
            report: None,
        })
    }

    /// Writes the model file atomically (the same format as the CLI's `model.json`).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.model.save(&path)).map_err(errors::ds)
    }

    /// f(x) at each row of `x` (N × d → N × d), or at one point (d → d). `mode` picks the
    /// push-forward: `tangent` (default), `variational`, `backward-jacobian` or `autograd`;
    /// all agree to solver accuracy. `precision="f32"` solves in f32 (`tangent` mode only;
    /// no learned speed, fixed steps): 1.8–2.3 × as fast, within about 1e-6 of the largest
    /// |f| (up to 1e-4 where a trained flow is stiff), for dense grids such as plots.
    #[pyo3(signature = (x, mode = "tangent", precision = "f64"))]
    fn velocity<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        mode: &str,
        precision: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mode = self::mode(mode)?;
        let precision: Precision = precision.parse().map_err(errors::ds)?;
        if precision == Precision::F32 && mode != JacobianMode::Tangent {
            return Err(PyValueError::new_err(format!(
                "precision f32 evaluates the tangent mode only, not `{mode}`"
            )));
        }
        let pts = Points::new(x, "x")?;
        let view = pts.view();
        let ds = &self.model.ds;
        let f = py
            .detach(|| match precision {
                Precision::F64 => ds.velocities_array(view, mode),
                Precision::F32 => ds.velocities_array_in(view, precision),
            })
            .map_err(errors::ds)?;
        Ok(if pts.single {
            f.row(0).to_owned().into_pyarray(py).into_any()
        } else {
            f.into_pyarray(py).into_any()
        })
    }

    /// The push-forward Jacobian J_1(y) = ∂φ_1/∂y at the latent preimage y = φ_1⁻¹(x) of each
    /// row of `x` (N × d → N × d × d; d → d × d), so that f(x) = J_1(y) f0(y).
    fn jacobian<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let pts = Points::new(x, "x")?;
        let view = pts.view();
        let j = py
            .detach(|| self.model.ds.jacobians_array(view))
            .map_err(errors::ds)?;
        Ok(if pts.single {
            j.index_axis(ndarray::Axis(0), 0)
                .to_owned()
                .into_pyarray(py)
                .into_any()
        } else {
            j.into_pyarray(py).into_any()
        })
    }

    /// The Lyapunov function V(x) = (y − y*)ᵀ K (y − y*), y = φ_1⁻¹(x), at each row of `x`
    /// (N × d → N; d → float). V(x*) = 0 and V decreases along every trajectory.
    fn lyapunov<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let pts = Points::new(x, "x")?;
        let view = pts.view();
        let (v, _) = py
            .detach(|| self.model.ds.lyapunov_array(view))
            .map_err(errors::ds)?;
        Ok(if pts.single {
            v[0].into_pyobject(py)?.into_any()
        } else {
            v.into_pyarray(py).into_any()
        })
    }

    /// Integrates ẋ = f(x) for `steps` steps of `dt` from `x0`: one start (d → (steps + 1) × d)
    /// or many in lockstep (N × d → N × (steps + 1) × d). `method` is `euler` (the LASA
    /// evaluation's) or `rk4`.
    #[pyo3(signature = (x0, dt, steps, method = "euler", mode = "tangent"))]
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        x0: &Bound<'py, PyAny>,
        dt: f64,
        steps: usize,
        method: &str,
        mode: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let config = RolloutConfig {
            stepper: stepper(method)?,
            mode: self::mode(mode)?,
            ..RolloutConfig::euler(dt, steps)
        };
        let pts = Points::new(x0, "x0")?;
        let view = pts.view();
        let paths = py
            .detach(|| self.model.ds.rollouts_array(view, &config))
            .map_err(errors::ds)?;
        if pts.single {
            let one = paths
                .into_iter()
                .next()
                .expect("one start gives one rollout");
            return Ok(one.into_pyarray(py).into_any());
        }
        let views: Vec<_> = paths.iter().map(|p| p.view()).collect();
        let all = ndarray::stack(ndarray::Axis(0), &views)
            .map_err(|e| PyValueError::new_err(format!("rollouts of different lengths: {e}")))?;
        Ok(all.into_pyarray(py).into_any())
    }

    /// State dimension d.
    #[getter]
    fn dim(&self) -> usize {
        self.model.ds.dim()
    }

    /// The equilibrium x* (f(x*) = 0 exactly).
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.model.ds.target().to_vec().into_pyarray(py)
    }

    /// The stored normalisation `{"scale", "offset", "unit"}` (x_task = scale · x + offset),
    /// or None.
    #[getter]
    fn normalization<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(n) = &self.model.normalization else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("scale", n.scale)?;
        d.set_item("offset", n.offset.clone())?;
        d.set_item("unit", n.unit.clone())?;
        Ok(Some(d))
    }

    /// What `fit` did (None for a loaded model), with the keys of `metrics.json`'s `training`:
    /// `initial_loss`, `final_loss`, `best_loss`, `best_iteration`, `iterations_run`,
    /// `rollbacks`, `termination` (`iterations`, `budget`, `patience` or `interrupted`),
    /// `history` [(iteration, monitored loss)] of the kept attempt, `kept_attempt` (its index;
    /// the `attempts` setting), `seconds` (every attempt).
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(r) = &self.report else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("initial_loss", r.initial_loss)?;
        d.set_item("final_loss", r.final_loss)?;
        d.set_item("best_loss", r.best_loss)?;
        d.set_item("best_iteration", r.best_iteration)?;
        d.set_item("iterations_run", r.iterations_run)?;
        d.set_item("rollbacks", r.rollbacks)?;
        let termination = serde_json::to_value(r.termination)
            .ok()
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_default();
        d.set_item("termination", termination)?;
        d.set_item("history", r.history.clone())?;
        d.set_item("kept_attempt", r.kept_attempt)?;
        d.set_item("seconds", r.seconds)?;
        Ok(Some(d))
    }

    fn __repr__(&self) -> String {
        format!(
            "DiffeoDS(dim={}, target={:?})",
            self.model.ds.dim(),
            self.model.ds.target()
        )
    }
}
