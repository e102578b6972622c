//! Times the metric's geodesic distance and the oracle's A* path on a 100 m x 100 m
//! floor (4 million cells): to a goal inside a closed room, and around a 80 m wall.
//! Run: `cargo run --release -p ego-sim --example geodesic_timing`.
#![allow(missing_docs, clippy::unwrap_used)]

use ego_sim::{BodyConfig, NavGrid, PathOptions, Scene, Wall};

fn main() {
    let mut s = Scene::empty([0.0, 0.0], [100.0, 100.0]);
    let wall = |from: [f64; 2], to: [f64; 2]| Wall {
        from,
        to,
        thickness: 0.1,
        height: 2.5,
        color: "white".into(),
        openings: Vec::new(),
    };
    s.walls.extend([
        wall([90.0, 90.0], [98.0, 90.0]),
        wall([98.0, 90.0], [98.0, 98.0]),
        wall([98.0, 98.0], [90.0, 98.0]),
        wall([90.0, 98.0], [90.0, 90.0]),
        wall([50.0, 0.0], [50.0, 80.0]),
    ]);
    let t = std::time::Instant::now();
    let g = NavGrid::new(&s, &BodyConfig::default());
    let build = t.elapsed().as_secs_f64();
    let time = |f: &dyn Fn() -> bool| {
        let t = std::time::Instant::now();
        let found = f();
        (t.elapsed().as_secs_f64(), found)
    };
    let (geo_none, a) = time(&|| g.geodesic_distance((2.0, 2.0), (94.0, 94.0)).is_some());
    let (path_none, b) = time(&|| {
        g.path((2.0, 2.0), (94.0, 94.0), &PathOptions::GEODESIC)
            .is_some()
    });
    let (geo_some, c) = time(&|| g.geodesic_distance((2.0, 2.0), (98.0, 2.0)).is_some());
    let d = g.geodesic_distance((2.0, 2.0), (98.0, 2.0)).unwrap();
    let d2 = g.geodesic_distance((10.0, 70.0), (60.0, 10.0)).unwrap();
    println!("{{\"distance_m\": {d:.4}, \"second_m\": {d2:.4}}}");
    println!(
        "{{\"grid_s\": {build:.3}, \"geodesic_unreachable_s\": {geo_none:.3}, \"path_unreachable_s\": {path_none:.3}, \"geodesic_reachable_s\": {geo_some:.3}, \"found\": [{a}, {b}, {c}]}}"
    );
}
