use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    (a.x - b.x) * 2
}

fn main() {}
