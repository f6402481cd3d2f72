use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3, n: f64) -> f64 {
    (a - b).norm().powi(n)
}

fn main() {}
