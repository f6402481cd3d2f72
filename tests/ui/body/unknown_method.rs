use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    (a - b).magnitude() - 1.0
}

fn main() {}
