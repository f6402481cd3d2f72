use phasespace::prelude::*;

#[constraint]
fn stretch(a: Vec3, b: Vec3, #[rest] r: f64) -> f64 {
    (a - b).norm()
}

fn main() {}
