use phasespace::prelude::*;

#[constraint]
fn pin(a: Vec3, #[rest] p: Vec3) -> f64 {
    (a - p).norm()
}

fn main() {}
