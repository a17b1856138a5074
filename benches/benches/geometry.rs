//! Our predicates against parry2d's on the queries the planners and the
//! simulator run most: disc–disc clearance (the simulator's contact test,
//! every opponent every tick), a point against a zone (coverage) and a
//! segment against a zone (visibility). Each cell runs over 1024 seeded
//! random inputs.

use criterion::{Criterion, criterion_group, criterion_main};
use sidestep_geometry::parry2d_f64::math::Isometry;
use sidestep_geometry::parry2d_f64::query::{self, PointQuery};
use sidestep_geometry::parry2d_f64::shape::{Ball, ConvexPolygon, Segment};
use sidestep_geometry::{Point2, Zone};
use std::hint::black_box;
use std::time::Duration;

fn points(n: usize, seed: u64) -> Vec<Point2<f64>> {
    let mut s = seed;
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
    };
    (0..n).map(|_| Point2::new(next(), next())).collect()
}

fn bench(c: &mut Criterion) {
    let a = points(1024, 1);
    let b = points(1024, 2);
    let mut g = c.benchmark_group("geometry");
    let (ra, rb) = (0.3, 0.35);
    g.bench_function("disc-clearance/own", |bn| {
        let mut i = 0;
        bn.iter(|| {
            i = (i + 1) % a.len();
            black_box((a[i] - b[i]).norm() - ra - rb)
        });
    });
    let (ba, bb) = (Ball::new(ra), Ball::new(rb));
    g.bench_function("disc-clearance/parry", |bn| {
        let mut i = 0;
        bn.iter(|| {
            i = (i + 1) % a.len();
            let (ia, ib) = (
                Isometry::translation(a[i].x, a[i].y),
                Isometry::translation(b[i].x, b[i].y),
            );
            black_box(query::distance(&ia, &ba, &ib, &bb).ok())
        });
    });
    let pentagon: Vec<Point2<f64>> = (0..5)
        .map(|k| {
            let t = f64::from(k) * std::f64::consts::TAU / 5.0;
            Point2::new(1.5 * t.cos(), 1.2 * t.sin())
        })
        .collect();
    let zone = Zone::new(&pentagon).expect("zone");
    let poly = ConvexPolygon::try_from(&zone).expect("polygon");
    let id = Isometry::identity();
    g.bench_function("zone-point/own", |bn| {
        let mut i = 0;
        bn.iter(|| {
            i = (i + 1) % a.len();
            black_box(zone.covers(a[i]))
        });
    });
    g.bench_function("zone-point/parry", |bn| {
        let mut i = 0;
        bn.iter(|| {
            i = (i + 1) % a.len();
            black_box(poly.contains_point(&id, &a[i]))
        });
    });
    g.bench_function("zone-segment/own", |bn| {
        let mut i = 0;
        bn.iter(|| {
            i = (i + 1) % a.len();
            black_box(zone.blocks(a[i], b[i]))
        });
    });
    g.bench_function("zone-segment/parry", |bn| {
        let mut i = 0;
        bn.iter(|| {
            i = (i + 1) % a.len();
            let seg = Segment::new(a[i], b[i]);
            black_box(query::intersection_test(&id, &seg, &id, &poly).ok())
        });
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(900));
    targets = bench
}
criterion_main!(benches);
