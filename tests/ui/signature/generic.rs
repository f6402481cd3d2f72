use phasespace::prelude::*;

#[constraint]
fn f<T>(a: Vec3, b: Vec3) -> f64 {
    (a - b).norm()
}

fn main() {}
