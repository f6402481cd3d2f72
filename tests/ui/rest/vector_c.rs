use phasespace::prelude::*;

#[constraint]
fn offset(a: Vec3, b: Vec3, #[rest] r: f64) -> Vec3 {
    a - b - Vec3::new(r, 0.0, 0.0)
}

fn main() {}
