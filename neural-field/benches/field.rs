//! Benchmarks: (a) tape-free single point, (b) forward + backward with tangents on a batch vs a
//! plain faer GEMM of the same shapes, (c) peak tape memory of (b) (printed), (d) tanh and its
//! derivatives over one layer's pre-activations (256 rows of 64); (b) and (d) also in f32
//! (ids ending `_f32`).

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use faer::{Accum, Mat, Par};
use neural_field::{Activation, Matrix, Network, NetworkSpec, Real, Tape, Workspace};
use std::hint::black_box;

const BATCH: usize = 1000;
const TANGENTS: usize = 2;

fn net(width: usize) -> Network {
    Network::new(NetworkSpec {
        seed: 1,
        ..NetworkSpec::mlp(2, 3, width, Activation::Tanh)
    })
    .unwrap()
}

fn inputs() -> (Matrix, Vec<Matrix>) {
    let x = Matrix::from_vec(
        BATCH,
        2,
        (0..2 * BATCH).map(|i| ((i as f64) * 0.37).sin()).collect(),
    );
    let tans = (0..TANGENTS)
        .map(|k| {
            Matrix::from_vec(
                BATCH,
                2,
                (0..2 * BATCH).map(|i| ((i + k) % 2) as f64).collect(),
            )
        })
        .collect();
    (x, tans)
}

/// One training-style pass: v and Dv·Tᵢ on the tape, L = Σ v² + Σ (Dv·Tᵢ)², backward (on a
/// tape of `T`, the inputs already in `T`).
fn forward_backward<T: Real>(
    net: &Network,
    x: &Matrix<T>,
    tans: &[Matrix<T>],
) -> (Vec<f64>, usize) {
    let mut tape = Tape::<T>::default();
    let p = net.params_on_tape(&mut tape);
    let xv = tape.constant(x.clone());
    let tv: Vec<_> = tans.iter().map(|m| tape.constant(m.clone())).collect();
    let (v, dv) = net.forward_tape(&mut tape, &p, xv, 0.5, &tv);
    let mut terms = Vec::new();
    for y in std::iter::once(v).chain(dv) {
        let s = tape.square(y);
        terms.push((T::ONE, tape.sum(s)));
    }
    let loss = tape.lincomb(None, &terms);
    let grads = tape.backward(loss);
    let mem = tape.memory_bytes() + grads.memory_bytes();
    (p.gradient(&grads), mem)
}

/// The GEMM shapes of `forward_backward` for an MLP [3 → w → w → w → 2] on m stacked rows:
/// forward Z = H W per layer; backward dW = Hᵀ G per layer and dH = G Wᵀ except for the input.
struct Gemms<T: Real> {
    fwd: Vec<(Mat<T>, Mat<T>, Mat<T>)>,
    dw: Vec<(Mat<T>, Mat<T>, Mat<T>)>,
    dh: Vec<(Mat<T>, Mat<T>, Mat<T>)>,
    flops: f64,
}

fn gemms<T: Real>(width: usize) -> Gemms<T> {
    let fill =
        |scale: fn(usize, usize) -> usize| move |a, b| T::from_f64(scale(a, b) as f64 * 1e-3);
    let m = BATCH * (1 + TANGENTS);
    let dims = [3, width, width, width, 2];
    let (mut fwd, mut dw, mut dh, mut flops) = (Vec::new(), Vec::new(), Vec::new(), 0.0);
    for (l, w) in dims.windows(2).enumerate() {
        let (i, o) = (w[0], w[1]);
        let f = 2.0 * (m * i * o) as f64;
        fwd.push((
            Mat::zeros(m, o),
            Mat::from_fn(m, i, fill(|a, b| a + b)),
            Mat::from_fn(i, o, fill(|a, b| a * b)),
        ));
        dw.push((
            Mat::zeros(i, o),
            Mat::from_fn(i, m, fill(|a, b| a + b)),
            Mat::from_fn(m, o, fill(|a, b| a * b)),
        ));
        flops += 2.0 * f;
        if l > 0 {
            dh.push((
                Mat::zeros(m, i),
                Mat::from_fn(m, o, fill(|a, b| a + b)),
                Mat::from_fn(o, i, fill(|a, b| a * b)),
            ));
            flops += f;
        }
    }
    Gemms { fwd, dw, dh, flops }
}

fn run_gemms<T: Real>(g: &mut Gemms<T>) {
    for (dst, a, b) in g
        .fwd
        .iter_mut()
        .chain(g.dw.iter_mut())
        .chain(g.dh.iter_mut())
    {
        faer::linalg::matmul::matmul(
            dst.as_mut(),
            Accum::Replace,
            a.as_ref(),
            b.as_ref(),
            T::ONE,
            Par::Seq,
        );
    }
}

fn bench_single_point(c: &mut Criterion) {
    let net = net(64);
    let mut ws = Workspace::new(&net);
    let x = [0.3, -0.4];
    let tangents = [1.0, 0.0, 0.0, 1.0];
    let (mut v, mut dv, mut jac) = ([0.0; 2], [0.0; 4], [0.0; 4]);
    c.bench_function("single_point/mlp3x64/v", |b| {
        b.iter(|| net.eval(black_box(&x), 0.5, &mut v, &mut ws))
    });
    c.bench_function("single_point/mlp3x64/v+2tangents", |b| {
        b.iter(|| net.eval_with_tangents(black_box(&x), 0.5, &tangents, &mut v, &mut dv, &mut ws))
    });
    c.bench_function("single_point/mlp3x64/jacobian", |b| {
        b.iter(|| net.jacobian(black_box(&x), 0.5, &mut jac, &mut ws))
    });
}

fn bench_batch(c: &mut Criterion) {
    let (x, tans) = inputs();
    let (x32, tans32): (Matrix<f32>, Vec<Matrix<f32>>) =
        (x.cast(), tans.iter().map(Matrix::cast).collect());
    for width in [64, 128, 256] {
        let net = net(width);
        let (_, mem) = forward_backward(&net, &x, &tans);
        let mut g = gemms::<f64>(width);
        let mut g32 = gemms::<f32>(width);
        println!(
            "width {width}: GEMM work {:.1} MFLOP per forward+backward; peak tape memory (values + gradients) {:.1} MiB",
            g.flops * 1e-6,
            mem as f64 / (1024.0 * 1024.0)
        );
        let mut group = c.benchmark_group(format!("batch1000_2tangents/width{width}"));
        group.bench_function("tape_forward_backward", |b| {
            b.iter(|| forward_backward(&net, black_box(&x), &tans))
        });
        group.bench_function("faer_gemm_same_shapes", |b| b.iter(|| run_gemms(&mut g)));
        group.bench_function("tape_forward_backward_f32", |b| {
            b.iter(|| forward_backward(&net, black_box(&x32), &tans32))
        });
        group.bench_function("faer_gemm_same_shapes_f32", |b| {
            b.iter(|| run_gemms(&mut g32))
        });
        group.finish();
    }
}

fn bench_activation(c: &mut Criterion) {
    let z: Vec<f64> = (0..256 * 64)
        .map(|i| 3.0 * ((i as f64) * 0.37).sin())
        .collect();
    let zeros = vec![0.0; z.len()];
    let mut group = c.benchmark_group("tanh over 256 x 64");
    group.bench_function("apply", |b| {
        b.iter_batched_ref(
            || z.clone(),
            |v| Activation::Tanh.apply(v),
            BatchSize::SmallInput,
        )
    });
    group.bench_function("apply_d1", |b| {
        b.iter_batched_ref(
            || (z.clone(), zeros.clone()),
            |(v, d1)| Activation::Tanh.apply_d1(v, d1),
            BatchSize::SmallInput,
        )
    });
    group.bench_function("apply_d1_d2", |b| {
        b.iter_batched_ref(
            || (z.clone(), zeros.clone(), zeros.clone()),
            |(v, d1, d2)| Activation::Tanh.apply_d1_d2(v, d1, d2),
            BatchSize::SmallInput,
        )
    });
    let (z32, zeros32): (Vec<f32>, Vec<f32>) =
        (z.iter().map(|v| *v as f32).collect(), vec![0.0; z.len()]);
    group.bench_function("apply_d1_d2_f32", |b| {
        b.iter_batched_ref(
            || (z32.clone(), zeros32.clone(), zeros32.clone()),
            |(v, d1, d2)| Activation::Tanh.apply_d1_d2(v, d1, d2),
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

criterion_group!(benches, bench_single_point, bench_batch, bench_activation);
criterion_main!(benches);
