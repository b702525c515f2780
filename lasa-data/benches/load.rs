//! Cost of reading one original file (container check + matrw parse + layout check) and of
//! the preprocessing chain.

use criterion::{Criterion, criterion_group, criterion_main};
use lasa_data::{DemoSplit, Shape, load, parse_mat};
use std::hint::black_box;

fn loading(c: &mut Criterion) {
    let bytes = std::fs::read(lasa_data::bundled_path(lasa_data::Shape::Sshape)).unwrap();
    c.bench_function("load_Sshape", |b| b.iter(|| load(black_box(Shape::Sshape))));
    c.bench_function("parse_Sshape_in_memory", |b| {
        b.iter(|| parse_mat(black_box(&bytes), Shape::Sshape, "Sshape.mat"))
    });
    let data = load(Shape::Sshape).unwrap();
    c.bench_function("normalize_subsample10_split_pairs", |b| {
        b.iter(|| {
            let n = black_box(&data).normalize().unwrap();
            let s = n.data.subsample_every(10).unwrap();
            s.split(&DemoSplit::All)
                .unwrap()
                .train
                .training_pairs_flat()
        })
    });
}

criterion_group!(benches, loading);
criterion_main!(benches);
