use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3, n: i32) -> f64 {
    (a - b).norm()
}

fn main() {}
